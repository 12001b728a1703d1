r"""Every steady state the solver can find at one parameter set: deflated Newton from several starts.

Deflation (Farrell, Birkisson & Funke 2015, SIAM J. Sci. Comput. 37 A2026): once roots
r_1 … r_k of F are known, Newton is applied to G(z) = m(z) F(z) with

    m(z) = Π_i ((ρ/‖z − r_i‖)^p + 1),   ‖·‖ the scaled RMS norm (u/u-scale, ln T, ln N),

which has the same roots except r_1 … r_k (where G → ∞). Its Newton step is the plain
Newton step δ = −J⁻¹F scaled by 1/(1 − ∇m·δ/m), so it costs one banded solve, as plain Newton
does. p = 2 and ρ = 0.03 (``POWER``, ``RADIUS``; see there).

Starts (:func:`starting_guesses`): the steady solver's own result (its built-in guess, with
its pseudo-transient fallback) is deflated from the outset; then seven u profiles, each
with the temperature profile of that known state: top-slip (material moving nearly with the
lower plate) and bottom-slip (material nearly at rest), the same two with shear across the
layer, the built-in guess, the analytic-limit profile (u linear from 0 to u_L) and a
central shear band. Each start is rerun (``per_start`` = 2) with all roots found so far
deflated. The search runs on ``COARSE`` = 16 cells and continues every root found there to
the grid asked for; it is staged: the two extreme starts first, the other five only unless
they leave exactly one admissible state and it is stable. With N ≫ the sample's weight the
two plates are nearly symmetric and nearly elastic plates let the shear concentrate at
either one: the top-slip and bottom-slip starts then converge to different states.
Numerical settings of the search (exposed as module constants, each justified where it is
defined): ``POWER``, ``RADIUS``, ``ABORT``, ``GIVE_UP``, ``WANDER``, ``DAMP``, ``COARSE``.
They decide how much the search costs and which states it finds, never a state's values
(each root is polished by plain Newton on the grid asked for).

A root is *admissible* when its shear rates and slips have the signs the steady equations
assume (:func:`transient.solve.family.admissible`); inadmissible roots are deflated too
(so that Newton is not drawn back to them) but are not states of the model. Each
admissible state gets its transient stability (:mod:`transient.solve.stability`).

The search is not a proof that no other state exists; :func:`sweep_states` adds every state
met by continuing from another parameter value (where the state is unique) to this one.

Which state the top-level keys of ``steady --json`` report (:func:`select`): the only stable
state if there is one; with several stable states, the one a start-up from rest reaches
(the transient from rest on the same grid, lower plate brought to u_L linearly in ``ramp``
= 0.2 s, the default scene's); with none, the steady solver's own result. (A start-up from
rest can also end on a state with a locked layer while a stable complete-shearing state
exists; no transient is run to detect that when the stable state is unique.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..physics.params import Material
from ..physics.switches import STEADY_PHYSICS, Physics
from . import steady
from .family import Family, admissible
from .stability import stability as _stability

#: deflation power p and radius ρ of m(z) = Π ((ρ/‖z − r_i‖)^p + 1): the deflation acts
#: within ~ρ of a known root. ρ = 0.03 (scaled RMS: 3 % in u/u_L and in ln T) is below the
#: distance between distinct states met (≳ 0.1); ρ = 1 (Farrell et al.'s shift 1) repelled
#: Newton from states 0.3–0.5 away and lost 15 % of the states found on a test grid.
POWER = 2.0
RADIUS = 0.03
#: cells of the grid the starts are searched on (the roots are then continued to the grid
#: asked for); an operator evaluation costs nearly as much at 16 cells as at 41
COARSE = 16
REFRESH = 1
ABORT = 3.0
#: a deflated Newton run whose (scaled) step has stayed above 1 for the last 5 of more than
#: GIVE_UP iterations is abandoned: plain Newton from the starts converges in ≤ 23
#: iterations where measured, its steps falling below 1 after ≤ 12
GIVE_UP = 14
#: ... and so is a run that drifts further than WANDER (scaled RMS: ln T by ~4 on average,
#: T by a factor 50) from its start: the starts lie within ~1 of the states they reach
WANDER = 4.0
#: Newton steps are damped to |Δ ln T| ≤ DAMP: 3 (the steady solver's cap) let the starts
#: jump to far, cold or hot states where each evaluation costs ~4x more; 1.5 found the most
#: states on a 162-case test grid (129 against 125 with 3 and 122 with 0.5) at 60 % of the cost
DAMP = 1.5


@dataclass(eq=False)
class State:
    """One steady state found (SI). ``label`` tells where the slip is."""

    z: np.ndarray = field(repr=False)
    diag: dict = field(repr=False)
    admissible: bool
    start: str  # the starting guess that found it
    growth_rate: float = math.nan  # 1/s (transient's least stable mode), admissible states only
    stable: bool = False

    @property
    def S(self) -> float:
        """Shear stress on the upper plate, Pa."""
        return self.diag["S"]

    @property
    def label(self) -> str:
        """"top-slip" or "bottom-slip" (one slip more than twice the other), else "both-plates"."""
        a, b = self.diag["slip_top"], self.diag["slip_bottom"]
        if a > 2 * b:
            return "top-slip"
        if b > 2 * a:
            return "bottom-slip"
        return "both-plates"

    def as_json(self) -> dict:
        """The ``branches`` entry of ``steady --json`` (SI; growth_rate in 1/s)."""
        d = self.diag
        return {"S": d["S"], "N": d["N"], "H": d["H"], "M_s": d["M_s"], "slip_top": d["slip_top"],
                "slip_bottom": d["slip_bottom"], "stable": bool(self.stable),
                "growth_rate": float(self.growth_rate), "label": self.label}


def starting_guesses(fam: Family, lam: float, known=None) -> list:
    """[(name, z)] of the starts listed in the module docstring (at the family's value λ).

    ``known``: a state z already found; its temperature profile (and load) then replaces the
    uniform one of the built-in guess in every start (the u profiles are the starts' own).
    A cold uniform T far from any state made each operator evaluation of a start ~4x dearer
    (the wall conditions fall back to bracketed solves) and Newton slower."""
    pr = fam.problem(lam)
    K = fam.K
    mat = pr.mat
    uL = pr.u_L
    Ng = pr.N
    H = pr.H_target if fam.volume else None
    if fam.volume:
        try:
            Ng = max(steady.analytic_limit(mat, uL, H=H, M=pr.M)["N"], 1.0)
        except Exception:  # the analytic limit has no state there: any positive load starts it
            Ng = 1e3
    u_b, w_b = steady._guess(mat, fam.physics, K, pr.M, Ng, uL, H)
    s = math.log(Ng) if fam.volume else None
    frac = (np.arange(K) + 0.5) / K  # 0 at the upper plate, 1 at the lower
    profiles = [
        ("top-slip", uL * (0.75 + 0.2 * frac)),
        ("bottom-slip", uL * (0.05 + 0.2 * frac)),
        ("bottom-slip, sheared", uL * (0.05 + 0.6 * frac)),
        ("top-slip, sheared", uL * (0.35 + 0.6 * frac)),
        ("built-in", u_b),
        ("analytic", uL * frac),
        ("central band", uL * (0.5 + 0.45 * np.tanh(8.0 * (frac - 0.5)))),
    ]
    if known is not None:
        _, w_b, s_k = fam.split(known)
        w_b = np.array(w_b)
        s = s_k
    return [(nm, fam.pack(u, w_b, s)) for nm, u in profiles]


def deflated_newton(fam: Family, z, lam, roots, *, power=POWER, radius=RADIUS, tol=1e-9, maxit=40,
                    refresh=None, abort=None):
    """(z, converged, iterations) of Newton on m(z)F(z) with the roots deflated.

    The Jacobian is refreshed every ``refresh`` iterations and whenever the step stops
    shrinking (Shamanskii's variant: a chord step costs one operator evaluation and a
    back-substitution instead of 8 evaluations and a factorisation); the converged root is
    polished by full Newton afterwards. Gives up when the step has stayed above 1 (scaled)
    for the last 5 iterations after the GIVE_UP-th, or when the iterate comes within
    ``abort`` × ρ of a known root (it is being drawn to it): a start that does not converge
    must cost little."""
    refresh = REFRESH if refresh is None else refresh
    abort = ABORT if abort is None else abort
    z = z.copy()
    z_start = z.copy()
    wz = fam.weights(lam)
    n = fam.n
    K = fam.K
    fac = None
    age = 0
    prev = math.inf
    hist = []
    for it in range(1, maxit + 1):
        if fac is None or age >= refresh:
            lin = fam.linearise(z, lam)
            if lin is None:
                return z, False, it
            fac = fam.factor(lin)
            G = lin.G
            age = 0
        else:
            G, ok = fam.G(z, lam)
            if not ok:
                return z, False, it
        d = fac.solve(-G)
        age += 1
        if d is None:
            return z, False, it
        nrm = float(np.max(np.abs(d * wz)))
        if not math.isfinite(nrm):
            return z, False, it
        if nrm < tol:
            return z + d, fam.G(z + d, lam)[1], it
        if age > 1 and nrm > 0.5 * prev:
            age = refresh  # a chord step that no longer contracts: new Jacobian next time
        hist.append(nrm)
        if it > GIVE_UP and min(hist[-5:]) > 1.0:
            return z, False, it
        last = hist[-5:]
        if len(last) == 5 and min(last) > 0.5 and max(last) < 1.5 * min(last):
            return z, False, it  # steps of constant size: drifting away, not converging
        e0 = (z - z_start) * wz
        if float(e0 @ e0) / n > WANDER ** 2:
            return z, False, it
        prev = nrm
        ratio = 0.0
        for r in roots:
            e = (z - r) * wz
            dist2 = float(e @ e) / n
            if dist2 <= (abort * radius) ** 2:
                return z, False, it
            mi = radius ** power * dist2 ** (-0.5 * power) + 1.0
            gi = -power * radius ** power * dist2 ** (-0.5 * power - 1.0) * float(e @ (d * wz)) / n
            ratio += gi / mi
        alpha = 1.0 / (1.0 - ratio) if ratio != 1.0 else 1.0
        step = alpha * d
        damp = min(1.0, DAMP / max(float(np.max(np.abs(step[1:2 * K:2]))), 1e-300))
        z = z + damp * step
    return z, False, maxit


def _same(fam, lam, a, b, tol=1e-7) -> bool:
    wz = fam.weights(lam)
    return float(np.max(np.abs((a - b) * wz))) < tol


def _search(fam: Family, lam: float, starts, roots: list, per_start: int):
    """Deflated Newton from each start; appends (start, z) of the new roots to ``roots``."""
    for name, z0 in starts:
        for _ in range(per_start):
            z, ok, _ = deflated_newton(fam, z0, lam, [r for _, r in roots])
            if not ok:
                break
            z, ok, _ = fam.newton(z, lam, maxit=6)  # polish without deflation
            if not ok or any(_same(fam, lam, z, r) for _, r in roots):
                break
            roots.append((name, z))


def find_states(fam: Family, lam: float, *, starts=None, with_stability: bool = True, per_start: int = 2,
                physics_t: Physics | None = None, first=None, coarse: int | None = COARSE,
                staged: bool = True) -> list:
    """All states found at λ (module docstring): admissible ones first (by S), each a
    :class:`State`. ``first``: (name, z) of a state already known (e.g. the steady solver's
    result), deflated from the outset. ``per_start``: how many roots one start may yield.
    ``coarse``: search on a grid of that many cells and continue each root found there to
    the family's grid by deflated Newton from its interpolated profile (None: search on the
    family's grid). ``staged``: run the two extreme starts (top-slip, bottom-slip) first and
    the other five only unless they leave exactly one admissible state and it is stable
    (the cheap case of one state costs two starts); False runs all seven."""
    fs = fam.with_points(coarse) if coarse is not None and fam.K > coarse else fam
    roots: list = []
    if first is not None:
        if fs is fam:
            roots.append(first)
        else:
            z, ok, _ = fs.newton(fam.regrid(first[1], fs), lam, maxit=10)
            if ok:
                roots.append((first[0], z))
    n_known = len(roots)
    st = starts if starts is not None else starting_guesses(fs, lam, roots[0][1] if roots else None)
    n1 = 2 if (staged and starts is None) else len(st)
    fine = [first] if first is not None else []
    cache: dict = {}

    def states_now():
        # roots of the search grid continued to the family's grid, classified (cached by id)
        if fs is fam:
            src = roots
        else:
            for name, zc in roots[n_known:]:
                if id(zc) in cache:
                    continue
                cache[id(zc)] = True
                z, ok, _ = deflated_newton(fam, fs.regrid(zc, fam), lam, [r for _, r in fine])
                if ok:
                    z, ok, _ = fam.newton(z, lam, maxit=6)
                if ok and not any(_same(fam, lam, z, r) for _, r in fine):
                    fine.append((name, z))
            src = fine
        out = []
        for name, z in src:
            key = ("state", id(z))
            if key not in cache:
                d = fam.diagnostics(z, lam)
                state = State(z=z, diag=d, admissible=admissible(d), start=name)
                if state.admissible and with_stability:
                    sres = _stability(fam, z, lam, physics_t=physics_t)
                    state.growth_rate, state.stable = sres.growth_rate, sres.stable
                cache[key] = state
            out.append(cache[key])
        return out

    _search(fs, lam, st[:n1], roots, per_start)
    out = states_now()
    adm = [x for x in out if x.admissible]
    # the cheap case: one admissible state, stable (or stability not asked for)
    if n1 < len(st) and not (len(adm) == 1 and (adm[0].stable or not with_stability)):
        _search(fs, lam, st[n1:], roots, per_start)
        out = states_now()
    out.sort(key=lambda s: (not s.admissible, s.S))
    return out


def sweep_states(fam: Family, lam: float, lam_unique: float, z_unique, **kw) -> list:
    """States at λ met by continuing the branch through z_unique at ``lam_unique`` (where the
    state is unique) up to λ: every crossing of λ along that branch (a branch with two folds
    crosses it three times). Returns the z of each crossing."""
    from .continuation import Continuation

    c = Continuation(fam, **kw)
    # continue past λ a little so that a crossing at the window's end is not lost
    far = lam + 0.5 * (lam - lam_unique)
    try:
        fam.check(far)
    except Exception:
        far = lam
    curve = c.run(z_unique, lam_unique, far, stability=False)
    out = []
    pts = curve.points
    for a, b in zip(pts[:-1], pts[1:]):
        if (a.lam - lam) * (b.lam - lam) <= 0 and a.lam != b.lam:
            w = (lam - a.lam) / (b.lam - a.lam)
            z, ok, _ = fam.newton((1 - w) * a.z + w * b.z, lam)
            if ok and not any(_same(fam, lam, z, q) for q in out):
                out.append(z)
    return out


@dataclass
class Selection:
    """The state the top-level keys report: its index in the admissible list and why."""

    index: int | None
    rule: str  # "unique stable state" | "start-up from rest" | "steady solver's own result" | "none"


def select(fam: Family, lam: float, states: list, own_z=None, *, ramp: float = 0.2, t_max: float = 30.0,
           physics_t: Physics | None = None) -> Selection:
    """Index (into ``states``) of the state the top-level keys report (module docstring)."""
    adm = [i for i, s in enumerate(states) if s.admissible]
    stable = [i for i in adm if states[i].stable]
    if len(stable) == 1:
        return Selection(stable[0], "unique stable state")
    if len(stable) > 1:
        from .startup import reached_from_rest

        j = reached_from_rest(fam, lam, [states[i].z for i in stable], ramp=ramp, t_max=t_max,
                              physics_t=physics_t)
        if j is not None:
            return Selection(stable[j], "start-up from rest")
    if own_z is not None:
        for i in adm:
            if _same(fam, lam, states[i].z, own_z):
                return Selection(i, "steady solver's own result")
    return Selection(adm[0] if adm else None, "none" if not adm else "steady solver's own result")


@dataclass
class Search:
    """Result of :func:`search` (SI): the family (free parameter u_L at the given value), the
    steady solver's own result, every state found and the selection of the reported one."""

    family: Family
    u_L: float
    own: object  # SteadyResult or None
    states: list
    selection: Selection

    @property
    def admissible(self) -> list:
        """The states of the model (admissible roots), by S."""
        return [s for s in self.states if s.admissible]

    @property
    def selected(self):
        """The state the top-level keys report (None if there is none)."""
        i = self.selection.index
        return None if i is None else self.states[i]

    def result(self, state: State):
        """The steady solver's result object (profiles, wall values) of a state."""
        r = self.family.result(state.z, self.u_L)
        r.converged = True
        r.points = self.family.K
        return r


def search(mat: Material, u_L: float, *, N: float | None = None, H: float | None = None,
           nu_mean: float | None = None, points: int = 41, physics: Physics = STEADY_PHYSICS,
           with_stability: bool = True, select_state: bool = True, ramp: float = 0.2) -> Search:
    """Steady states of complete shearing at u_L (m/s) under N (Pa) or at H (m) / ν̄: the
    steady solver's own result, every state found (:func:`find_states`, with stability) and
    the :class:`Selection` of the state the top-level keys report (:func:`select`)."""
    fam = Family(mat, "u_L", N=N, H=H, nu_mean=nu_mean, points=points, physics=physics)
    pr = fam.problem(u_L)
    own = steady.solve_layer(mat, u_L, M=pr.M, N=N, H=pr.H_target if fam.volume else None, points=points,
                             physics=physics, raise_on_failure=False)
    first = None
    own_z = None
    if own.converged:
        own_z = fam.pack(own.u, own.w, math.log(own.N) if fam.volume else None)
        first = ("steady solver", own_z)
    states = find_states(fam, u_L, with_stability=with_stability, first=first)
    sel = select(fam, u_L, states, own_z, ramp=ramp) if select_state else Selection(None, "not selected")
    return Search(fam, float(u_L), own if own.converged else None, states, sel)


def steady_report(mat: Material, u_L: float, *, N: float | None = None, H: float | None = None,
                  nu_mean: float | None = None, points: int = 41, physics: Physics = STEADY_PHYSICS) -> dict:
    """What ``steady --json`` reports for complete shearing at u_L (m/s) under N (Pa) or at
    H (m) / ν̄ (SI): the top-level keys of the selected state (:func:`select`), ``branches``
    (every admissible state, :meth:`State.as_json`), ``multiple``, ``selected_branch`` (its
    index there) and ``selected_by``. Raises NoSolution where complete shearing has no state."""
    found = search(mat, u_L, N=N, H=H, nu_mean=nu_mean, points=points, physics=physics)
    adm = found.admissible
    if not adm:
        raise steady.NoSolution(
            f"complete shearing does not exist at u_L = {u_L} m/s: the shear rate at the lower plate would "
            f"reverse (below the terminus) or a slip would change sign; try --partial or a larger --uL")
    out = found.result(found.selected).as_json()
    out["branches"] = [s.as_json() for s in adm]
    out["multiple"] = len(adm) > 1
    out["selected_branch"] = next(i for i, s in enumerate(adm) if s is found.selected)
    out["selected_by"] = found.selection.rule
    return out
