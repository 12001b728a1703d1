r"""Pseudo-arclength continuation of steady states in one parameter, with folds and branch ends.

A branch is a curve (z(σ), λ(σ)) of zeros of the steady equations G(z; λ) = 0
(:class:`~transient.solve.family.Family`: complete shearing at constant load or volume, or a
shear layer of mass M_s over a locked layer), parameterised by the arclength σ in the scaled
variables ζ = z·w (u divided by its scale, ln T and ln N as they are) and μ = λ/λ_s
(λ_s = the width of the requested window):

    ‖(dζ, dμ)‖² = |dζ|²/n + dμ²       (n unknowns: the state's RMS change counts like μ).

Each step predicts along the unit tangent t and corrects by Newton on G = 0 and the
arclength row t·((ζ, μ) − (ζ_b, μ_b)) = σ; the Newton matrix is the banded Jacobian bordered
by ∂G/∂λ and the arclength row (and, at constant volume, the height constraint), solved with
one banded LU and a 2 × 2 (or 1 × 1) Schur complement. The tangent solves the same bordered
matrix with right-hand side (0, 1); its orientation follows the previous one.

Events between two points are located by :func:`scipy.optimize.brentq` on σ, every trial
point being a corrected point at that arclength from the earlier point:

* a **fold**: the tangent's λ-component changes sign (λ is extremal along the curve). λ at a
  fold is quadratic in σ, so an error δσ moves λ_fold by O(δσ²): the located fold is
  exact to round-off and does not depend on the step size (tested with two step sizes);
* a **branch end** (terminal): an admissibility margin of :func:`~transient.solve.family.margins`
  crosses 0: ∂u/∂y at the lower wall (the terminus of complete shearing, or the end of a
  partial-shearing curve S(M_s)), at the upper wall or inside, or a wall slip reverses.
  Beyond it the fixed-sign equations have zeros that are not states of the model;
* the window's ends λ = ``lam_to`` (and λ = ``lam_from`` for a branch that folds back),
  where the point is polished by Newton at exactly that λ.

Step control (exposed, no influence on the located events or end points): first step
``ds``, at most ``ds_max``, at least ``ds_min`` (below it the continuation stops with reason
"step"); a step grows ×1.5 after a corrector that converged in ≤ 3 iterations and shrinks
÷1.5 above 5; a step whose tangent turns by more than ``max_turn`` radians is halved (so that
the corrector cannot jump to a neighbouring branch).

Stability of each point (optional) is that of the transient (:mod:`transient.solve.stability`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..physics.params import ParameterError
from .family import Family, admissible, margins
from .stability import stability as _stability


_PRIORITY = ("fold", "end:bottom", "end:top", "end:interior", "end:slip_bottom", "end:slip_top", "bound")


@dataclass
class Point:
    """One point of a branch: parameter λ, state z, unit tangent t (scaled, length n + 1)."""

    lam: float
    z: np.ndarray = field(repr=False)
    t: np.ndarray = field(repr=False)
    diag: dict = field(repr=False)
    kind: str = "regular"  # regular | start | fold | end | bound
    growth_rate: float = math.nan  # 1/s; NaN if not computed
    iterations: int = 0

    @property
    def stable(self) -> bool:
        """Growth rate < 0 (False where it was not computed)."""
        return bool(self.growth_rate < 0.0)


@dataclass
class Curve:
    """A traced branch: its points in order of arclength, why it stopped, and its family.

    ``reason``: "bound" (reached ``lam_to`` or came back to ``lam_from``), "end:<margin>" (the
    state stops being a physical forward shear there: ``end:bottom`` is the terminus of
    complete shearing / the end of an S(M_s) curve), "step" (step size below ds_min), or
    "points" (max_points reached)."""

    family: Family
    points: list
    reason: str
    ds: float = 0.0

    @property
    def folds(self) -> list:
        """The fold points, in order along the curve."""
        return [p for p in self.points if p.kind == "fold"]

    @property
    def lam(self) -> np.ndarray:
        """The parameter at every point (units of the parameter)."""
        return np.array([p.lam for p in self.points])

    def series(self, key: str) -> np.ndarray:
        """A diagnostic (see Family.diagnostics) along the curve."""
        return np.array([p.diag[key] for p in self.points])


class Continuation:
    """Pseudo-arclength continuation in the free parameter of ``family`` (module docstring).

    Args: tol — corrector tolerance on the scaled max-norm of the Newton step; ds, ds_max,
    ds_min — step sizes in the scaled arclength; max_turn — largest tangent turn per step
    (rad); max_points — cap on the number of points.
    """

    def __init__(self, family: Family, *, tol: float = 1e-10, ds: float = 0.02, ds_max: float = 0.1,
                 ds_min: float = 1e-7, max_turn: float = 0.3, max_points: int = 2000):
        self.f = family
        self.tol = tol
        self.ds = ds
        self.ds_max = ds_max
        self.ds_min = ds_min
        self.max_turn = max_turn
        self.max_points = max_points
        self.lam_s = 1.0
        self.wz = None

    # ------------------------------------------------------------------------------ helpers
    def _scaled(self, z, lam):
        return np.concatenate([z * self.wz, [lam / self.lam_s]])

    def _row(self, t):
        """The arclength row in unscaled variables for the scaled direction t."""
        n = self.f.n
        return (t[:n] * self.wz / n).reshape(1, n), t[n] / self.lam_s

    def _dot(self, a, b):
        n = self.f.n
        return float(a[:n] @ b[:n]) / n + float(a[n] * b[n])

    def _norm(self, v):
        n = self.f.n
        return math.sqrt(float(v[:n] @ v[:n]) / n + float(v[n]) ** 2)

    def _bordered(self, z, lam, t_ref):
        """(lin, G_λ, row_z, row_λ) at (z, λ) for the reference direction t_ref, or None."""
        lin = self.f.linearise(z, lam)
        if lin is None:
            return None
        Gl, ok = self.f.G_lambda(z, lam, lin.G)
        if not ok or not np.all(np.isfinite(Gl)):
            return None
        rz, rl = self._row(t_ref)
        return lin, Gl, rz, rl

    def tangent(self, z, lam, t_ref):
        """Unit scaled tangent at (z, λ) oriented along t_ref (t·t_ref > 0), or None."""
        b = self._bordered(z, lam, t_ref)
        if b is None:
            return None
        lin, Gl, rz, rl = b
        sol = self.f.solve(lin, np.zeros(self.f.n), Gl.reshape(-1, 1), rz, np.array([[rl]]), np.array([1.0]))
        if sol is None:
            return None
        v = np.concatenate([sol[0][:, 0] * self.wz, [sol[1][0, 0] / self.lam_s]])
        v /= self._norm(v)
        return v

    def correct(self, base: Point, sigma: float):
        """(z, λ, iterations): the curve point at scaled arclength σ from ``base`` along its
        tangent, or None if Newton fails there."""
        n = self.f.n
        t = base.t
        z = base.z + sigma * t[:n] / self.wz
        lam = base.lam + sigma * t[n] * self.lam_s
        zb = self._scaled(base.z, base.lam)
        prev = math.inf
        for it in range(1, 9):
            try:
                b = self._bordered(z, lam, t)
            except ParameterError:
                return None
            if b is None:
                return None
            lin, Gl, rz, rl = b
            a = self._scaled(z, lam) - zb
            arc = float(t[:n] @ a[:n]) / n + float(t[n] * a[n]) - sigma
            sol = self.f.solve(lin, -lin.G, Gl.reshape(-1, 1), rz, np.array([[rl]]), np.array([-arc]))
            if sol is None:
                return None
            dz, dl = sol[0][:, 0], float(sol[1][0, 0])
            nrm = max(float(np.max(np.abs(dz * self.wz))), abs(dl) / self.lam_s)
            if not math.isfinite(nrm) or nrm > 1.0:
                return None
            z = z + dz
            lam = lam + dl
            if nrm < self.tol or (prev < 1e-8 and nrm > 0.25 * prev):
                try:
                    _, ok = self.f.G(z, lam)
                except ParameterError:
                    return None
                return (z, lam, it) if ok else None
            prev = nrm
        return None

    def _point(self, z, lam, t_ref, kind="regular", its=0):
        t = self.tangent(z, lam, t_ref)
        if t is None:
            return None
        return Point(lam=float(lam), z=z, t=t, diag=self.f.diagnostics(z, lam), kind=kind, iterations=its)

    def point_at(self, base: Point, sigma: float, kind="regular"):
        """Corrected point with its tangent at arclength σ from base, or None."""
        c = self.correct(base, sigma)
        if c is None:
            return None
        return self._point(c[0], c[1], base.t, kind, c[2])

    # ------------------------------------------------------------------------------ events
    def _events(self, a: Point, b: Point, lam_lo, lam_hi):
        """Sign changes between consecutive points a and b: list of (name, function of a Point)."""
        n = self.f.n
        ev = []
        if a.t[n] * b.t[n] < 0:
            ev.append(("fold", lambda p: p.t[n]))
        ma, mb = margins(a.diag), margins(b.diag)
        for k in ma:
            if ma[k] >= 0.0 > mb[k]:
                ev.append(("end:" + k, lambda p, k=k: margins(p.diag)[k]))
        for bound in (lam_lo, lam_hi):
            if (a.lam - bound) * (b.lam - bound) < 0 or (b.lam == bound != a.lam):
                ev.append(("bound", lambda p, bound=bound: p.lam - bound))
        return ev

    def _locate(self, a: Point, sigma_b: float, fun):
        """Arclength in (0, σ_b) where fun changes sign, and the point there."""
        cache = {}

        def F(s):
            p = self.point_at(a, s)
            if p is None:
                raise RuntimeError("corrector failed while locating an event")
            cache[s] = p
            return float(fun(p))

        fa = float(fun(a))
        if fa == 0.0:
            return 0.0, a
        s = brentq(F, 0.0, sigma_b, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
        p = cache.get(s) or self.point_at(a, s)
        return s, p

    # ------------------------------------------------------------------------------ driver
    def run(self, z0, lam_from: float, lam_to: float, *, stability: bool = True, start_kind: str = "start",
            physics_t=None, window=None) -> Curve:
        """Trace the branch through the steady state z0 at λ = lam_from towards lam_to.

        z0 must be a converged zero at lam_from (it is polished here). The branch is followed
        until it reaches lam_to, comes back to lam_from, ends (admissibility margin) or the
        step size underflows. ``stability``: compute the transient growth rate of every point
        (``physics_t``: the transient's physics, default smoothed widths). ``window``:
        (lo, hi) bounds of λ instead of (lam_from, lam_to) (lam_from inside it)."""
        f = self.f
        f.check(lam_from)
        f.check(lam_to)
        if lam_to == lam_from:
            raise ParameterError("parameter window is empty: --from equals --to")
        lam_lo, lam_hi = (min(lam_from, lam_to), max(lam_from, lam_to)) if window is None else window
        self.lam_s = abs(lam_hi - lam_lo)
        self.wz = f.weights(lam_from)
        z, ok, _ = f.newton(z0, lam_from)
        if not ok:
            raise RuntimeError("the starting state is not a converged steady state")
        n = f.n
        e = np.zeros(n + 1)
        e[n] = math.copysign(1.0, lam_to - lam_from)
        p0 = self._point(z, lam_from, e, start_kind)
        if p0 is None:
            raise RuntimeError("no tangent at the starting state")
        pts = [p0]
        sigma = self.ds
        reason = "points"
        while len(pts) < self.max_points:
            a = pts[-1]
            b = self.point_at(a, sigma)
            if b is not None and self._dot(a.t, b.t) < math.cos(self.max_turn):
                b = None  # the tangent turned too far: a smaller step
            if b is None:
                sigma *= 0.5
                if sigma < self.ds_min:
                    reason = "step"
                    break
                continue
            evs = self._events(a, b, lam_lo, lam_hi)
            if evs:
                located = []
                for nm, fn in evs:
                    try:
                        s, p = self._locate(a, sigma, fn)
                    except (RuntimeError, ValueError):
                        continue
                    located.append((s, nm, p))
                # events that coincide (the terminus: ∂u/∂y and the slip at the lower wall vanish
                # together) are named by the first of _PRIORITY
                located.sort(key=lambda x: (round(x[0] / sigma, 7), _PRIORITY.index(x[1])))
                stop = None
                for s, nm, p in located:
                    if nm == "fold":
                        p.kind = "fold"
                        pts.append(p)
                    else:
                        stop = (s, nm, p)
                        break
                if stop is not None:
                    s, nm, p = stop
                    if nm == "bound":
                        bound = lam_hi if abs(p.lam - lam_hi) < abs(p.lam - lam_lo) else lam_lo
                        zz, ok, _ = f.newton(p.z, bound)
                        if ok:
                            q = self._point(zz, bound, p.t, "bound")
                            if q is not None:
                                p = q
                        p.kind = "bound"
                        reason = "bound"
                    else:
                        p.kind = "end"
                        reason = nm
                    pts.append(p)
                    break
            pts.append(b)
            if b.iterations <= 3:
                sigma = min(sigma * 1.5, self.ds_max)
            elif b.iterations > 5:
                sigma /= 1.5
        if stability:
            for p in pts:
                p.growth_rate = _stability(f, p.z, p.lam, physics_t=physics_t).growth_rate
        return Curve(family=f, points=pts, reason=reason, ds=self.ds)


def trace(family: Family, z0, lam_from: float, lam_to: float, *, stability: bool = True, **kw) -> Curve:
    """Convenience wrapper: ``Continuation(family, **kw).run(z0, lam_from, lam_to)``."""
    return Continuation(family, **kw).run(z0, lam_from, lam_to, stability=stability)


def is_admissible(point: Point) -> bool:
    """The point is a physical forward shear (see :func:`transient.solve.family.admissible`)."""
    return admissible(point.diag)


def _on_curve(fam, lam, z, curves, tol=1e-6) -> bool:
    """z (a state at λ) is the start or a window end at λ of one of the curves."""
    wz = fam.weights(lam)
    for c in curves:
        for p in (c.points[0], c.points[-1]):
            if p.lam == lam and float(np.max(np.abs((p.z - z) * wz))) < tol:
                return True
    return False


def trace_all(family: Family, lam_from: float, lam_to: float, *, stability: bool = True, states=None,
              **kw) -> list:
    """Every branch through the admissible states found at lam_from (deflated search,
    :func:`transient.solve.branches.find_states`), each traced towards lam_to; a state that
    another curve already reached (its fold brought it back to lam_from) is not traced
    again. ``states``: the z to start from instead of a search. Returns the curves."""
    if states is None:
        from .branches import find_states

        states = [s.z for s in find_states(family, lam_from, with_stability=False, staged=False) if s.admissible]
    curves: list = []
    for z in states:
        if _on_curve(family, lam_from, z, curves):
            continue
        curves.append(Continuation(family, **kw).run(z, lam_from, lam_to, stability=stability))
    return curves


def terminus_branches(mat, nu_mean: float, *, points: int = 41, uL_start: float | None = None,
                      physics=None, stability: bool = True) -> list:
    """The end of every complete-shearing branch at mean solids fraction ν̄ when u_L is
    lowered from ``uL_start`` (default 20 √(g d), as :func:`transient.solve.steady.terminus`):
    each admissible state found there is continued in u_L down to uL_start/100 and its end
    located (``end:bottom``: ∂u/∂y = 0 at the lower plate, the terminus; another reason if a
    slip reverses first). Returns dicts with uL_min (m/s), uL_min_over_sqrt_gd, N, S (Pa),
    H (m), reason, stable (at the end), folds (u_L of each fold, m/s)."""
    from ..physics.switches import STEADY_PHYSICS

    fam = Family(mat, "u_L", nu_mean=nu_mean, points=points, physics=physics or STEADY_PHYSICS)
    u0 = uL_start if uL_start is not None else 20.0 * mat.sqrt_gd
    curves = trace_all(fam, u0, u0 / 100.0, stability=stability)
    out = []
    for c in curves:
        q = c.points[-1]
        out.append({"uL_min": q.lam, "uL_min_over_sqrt_gd": q.lam / mat.sqrt_gd, "N": q.diag["N"], "S": q.diag["S"],
                    "H": q.diag["H"], "reason": c.reason, "stable": q.stable, "growth_rate": q.growth_rate,
                    "folds": [p.lam for p in c.folds]})
    return out


def crossings(family: Family, curve: Curve, lam: float) -> list:
    """States z of ``curve`` at λ: Newton at λ from each pair of consecutive points that
    brackets it (a curve with folds crosses a value several times)."""
    out = []
    pts = curve.points
    for a, b in zip(pts[:-1], pts[1:]):
        if (a.lam - lam) * (b.lam - lam) <= 0 and a.lam != b.lam:
            w = (lam - a.lam) / (b.lam - a.lam)
            z, ok, _ = family.newton((1 - w) * a.z + w * b.z, lam)
            if ok:
                out.append(z)
    return out


def trace_window(family: Family, lo: float, hi: float, *, starts=None, stability: bool = True, **kw) -> list:
    """Every branch met in the window [lo, hi] from the states found at each value of
    ``starts`` (default lo, the middle and hi): a state not already on a traced curve is
    continued to both ends of the window and the two halves joined into one curve. Returns
    the curves (points ordered along each)."""
    from .branches import find_states

    starts = (lo, 0.5 * (lo + hi), hi) if starts is None else starts
    curves: list = []
    wz = None
    for lam0 in starts:
        wz = family.weights(lam0)
        states = [s.z for s in find_states(family, lam0, with_stability=False, staged=False) if s.admissible]
        for z in states:
            known = [q for c in curves for q in crossings(family, c, lam0)]
            if any(float(np.max(np.abs((z - q) * wz))) < 1e-6 for q in known):
                continue
            halves = []
            for end in (lo, hi):
                if end == lam0:
                    continue
                halves.append(Continuation(family, **kw).run(z, lam0, end, stability=stability, window=(lo, hi)))
            if len(halves) == 2:
                a, b = halves
                a.points[0].kind = "regular"
                pts = a.points[::-1] + b.points[1:]
                reason = f"{a.reason}|{b.reason}"
            else:
                pts, reason = halves[0].points, halves[0].reason
            curves.append(Curve(family=family, points=pts, reason=reason, ds=halves[0].ds))
    return curves
