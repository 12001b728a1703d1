r"""The discrete steady equations as a one-parameter family G(z; λ) = 0, with bordered banded solves.

The unknowns z are the steady solver's (:mod:`transient.solve.steady`): per cell u (m/s)
and w = ln T, interleaved [u0, w0, u1, w1, …], and at constant volume one more, s = ln N,
with one more equation, H(x, s) − H_target = 0. The equations are the operator's load-mode
rates with the Coulomb signs of the physical branch of forward shear (eps = 0), as in the
steady solver. λ is one of

* ``u_L`` (m/s), ``N`` (Pa, constant load only), ``nu_mean`` (ν̄, constant volume:
  H_target = M/(ρ_p ν̄)), ``M_s`` (kg/m², the mass of a shear layer over a locked layer,
  partial shearing at given u_L and N), or
* any :class:`~transient.physics.params.Material` parameter (``e_w``, ``e_p``,
  ``phi_prime``, ``Fr`` …; SI, angles in degrees).

Every linear solve is one banded LU (:func:`scipy.linalg.solve_banded`, l = u = 3) of the
load-mode block-tridiagonal Jacobian with several right-hand sides, and a small dense Schur
complement for the border (the column ∂F/∂s and the height row in volume mode, the column
∂G/∂λ and the arclength row in continuation): O(K) work per step, the structure of
``steady._Problem.step``.

:func:`admissible` tells a physical state from a zero of the fixed-sign equations whose
shear rate or slips have the wrong sign (those are not steady states of the model: the
Coulomb signs they were computed with do not hold there).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.linalg import lapack, solve_banded

from ..discrete import operator as op
from ..discrete.layout import Diagnostics
from ..discrete.jacobian import block_jacobian
from ..physics.params import PARAMETER_DOC, Material, ParameterError
from ..physics.switches import STEADY_PHYSICS, Physics
from . import steady

#: parameters of the configuration (not of the material) that can be continued, with units
STATE_PARAMS = {"u_L": "m s-1", "N": "Pa", "nu_mean": "1", "M_s": "kg m-2"}
_MATERIAL_FIELDS = tuple(f.name for f in dataclasses.fields(Material) if f.name != "name")
_LONG = {"u_L": "lower-plate speed", "N": "normal load on the upper plate",
         "nu_mean": "mean solids fraction", "M_s": "mass of the shear layer per unit area"}


def param_units(name: str) -> str:
    """Units (CF string) of a continuation parameter."""
    if name in STATE_PARAMS:
        return STATE_PARAMS[name]
    unit = PARAMETER_DOC.get(name, ("1",))[0]
    return "degree" if unit == "deg" else unit


def param_long_name(name: str) -> str:
    """Long name of a continuation parameter."""
    if name in _LONG:
        return _LONG[name]
    return PARAMETER_DOC.get(name, ("", name))[1]


def check_param_name(name: str) -> None:
    """Raise ParameterError unless ``name`` can be continued."""
    if name not in STATE_PARAMS and name not in _MATERIAL_FIELDS:
        raise ParameterError(f"parameter 'param' = {name!r} is not one of u_L, N, nu_mean, M_s or a material "
                             f"parameter ({', '.join(sorted(_MATERIAL_FIELDS))})")


def bordered_solve(ab, B, C, Dc, r, q):
    """Solve [A B; C Dc] [x; y] = [r; q] with A banded (l = u = 3, LAPACK storage ``ab``).

    B: (n, m) border columns, C: (m, n) border rows, Dc: (m, m) corner, r: (n,) or (n, k),
    q: (m,) or (m, k). One banded factorisation with m + k right-hand sides and an m × m
    Schur complement. Returns (x, y) or None if a solve fails or is not finite."""
    r2 = r.reshape(r.shape[0], -1)
    k = r2.shape[1]
    m = B.shape[1]
    try:
        Y = solve_banded((3, 3), ab, np.concatenate([r2, B], axis=1), check_finite=False)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(Y)):
        return None
    if m == 0:
        return Y, np.zeros((0, k))
    Yr, YB = Y[:, :k], Y[:, k:]
    S = Dc - C @ YB
    try:
        y = np.linalg.solve(S, q.reshape(m, k) - C @ Yr)
    except np.linalg.LinAlgError:
        return None
    x = Yr - YB @ y
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        return None
    return x, y


@dataclasses.dataclass
class Linearisation:
    """∂G/∂z at one point: banded part ``ab`` (the load-mode J), the volume border (column
    ``Bs`` = ∂F/∂s, row ``Cs`` = ∂H/∂x, corner ``Ds`` = ∂H/∂s; empty in load mode) and G."""

    ab: np.ndarray
    Bs: np.ndarray
    Cs: np.ndarray
    Ds: np.ndarray
    G: np.ndarray


class Factored:
    """LU factors of ∂G/∂z (banded LAPACK gbtrf, and the volume border's Schur complement),
    for repeated solves with one Jacobian (:meth:`Family.factor`)."""

    def __init__(self, lin: Linearisation):
        n2 = lin.ab.shape[1]
        a = np.zeros((10, n2))
        a[3:] = lin.ab
        self.lu, self.piv, info = lapack.dgbtrf(a, 3, 3)
        self.ok = info == 0
        self.nb = lin.Bs.shape[1]
        self.lin = lin
        if self.ok and self.nb:
            self.YB = self._banded(lin.Bs)
            self.S = lin.Ds - lin.Cs @ self.YB
            self.ok = bool(np.all(np.isfinite(self.YB)) and np.all(self.S != 0.0))

    def _banded(self, r):
        x, info = lapack.dgbtrs(self.lu, 3, 3, r, self.piv)
        return x

    def solve(self, r):
        """y with ∂G/∂z y = r (r of length n), or None if not finite."""
        if not self.ok:
            return None
        n2 = self.lu.shape[1]
        x = self._banded(r[:n2])
        if self.nb:
            ys = np.linalg.solve(self.S, r[n2:] - self.lin.Cs @ x)
            x = np.concatenate([x - self.YB @ ys, ys])
        return x if np.all(np.isfinite(x)) else None


class Family:
    """Steady equations of complete shearing (lower wall the plate) or of a shear layer over a
    locked layer (``M_s`` given or continued), in one free parameter ``param``.

    Args (SI):
        mat: material
        param: name of the free parameter (module docstring)
        u_L: lower-plate speed, m/s (not needed when param = "u_L")
        N: load, Pa (constant load; not needed when param = "N")
        H: height held, m, or nu_mean: mean solids fraction (constant volume)
        M_s: mass of a shear layer over a locked layer, kg/m² (partial shearing; the layer's
            lower wall is then the locked surface, ``bottom = "interface"``)
        points: cells of equal mass
        physics: switches; the Coulomb signs are those of forward shear (eps = 0) unless
            the caller passes a smoothed Physics (the transient's own equations)
    The other values are fixed; the value of the free one is the argument λ of the methods.
    """

    def __init__(self, mat: Material, param: str, *, u_L: float | None = None, N: float | None = None,
                 H: float | None = None, nu_mean: float | None = None, M_s: float | None = None,
                 points: int = 41, physics: Physics = STEADY_PHYSICS):
        check_param_name(param)
        if int(points) < 3:
            raise ParameterError(f"parameter 'points' = {points} is outside the allowed range >= 3")
        self.mat = mat
        self.param = param
        self.K = int(points)
        self.physics = physics
        self.volume = H is not None or nu_mean is not None or param == "nu_mean"
        self.partial = M_s is not None or param == "M_s"
        self.bottom = "interface" if self.partial else "plate"
        if self.volume and (param == "N" or N is not None):
            raise ParameterError("at constant volume N is an unknown: give --N (constant load) or --H/--nu-mean "
                                 "(constant volume), not both, and do not continue in N there")
        if self.volume and self.partial:
            raise ParameterError("partial shearing (M_s) is continued at constant load only: give --N")
        self.u_L = None if u_L is None else float(u_L)
        self.N = None if N is None else float(N)
        self.H = None if H is None else float(H)
        self.nu_mean = None if nu_mean is None else float(nu_mean)
        self.M_s = None if M_s is None else float(M_s)
        need = {"u_L": self.u_L, "N": self.N if not self.volume else 0.0}
        for k, v in need.items():
            if param != k and v is None:
                raise ParameterError(f"parameter '{k}' is needed (only '{param}' is free)")
        if self.partial and param != "M_s" and self.M_s is None:
            raise ParameterError("parameter 'M_s' is needed for a shear layer over a locked layer")
        if self.volume and param != "nu_mean" and self.H is None and self.nu_mean is None:
            raise ParameterError("give H or nu_mean at constant volume")
        self._kw = dict(u_L=u_L, N=N, H=H, nu_mean=nu_mean, M_s=M_s, points=points)
        self.nb = 1 if self.volume else 0  # border unknowns besides λ
        self.n = 2 * self.K + self.nb
        self._cache: dict = {}

    def with_physics(self, physics: Physics) -> "Family":
        """The same family with other physics switches (e.g. the transient's smoothed signs)."""
        return Family(self.mat, self.param, physics=physics, **self._kw)

    def with_points(self, points: int) -> "Family":
        """The same family on another grid of ``points`` cells."""
        kw = dict(self._kw, points=int(points))
        return Family(self.mat, self.param, physics=self.physics, **kw)

    def regrid(self, z, other: "Family"):
        """The state z of this family interpolated (linearly in the mass coordinate) onto the
        grid of ``other`` (same configuration, other number of cells)."""
        xa = (np.arange(self.K) + 0.5) / self.K
        xb = (np.arange(other.K) + 0.5) / other.K
        u, w, s = self.split(z)
        return other.pack(np.interp(xb, xa, u), np.interp(xb, xa, w), s)

    # ------------------------------------------------------------------------------ configuration
    def check(self, lam: float) -> None:
        """ParameterError (naming the parameter and its range) if λ is not allowed."""
        self.config(lam)

    def config(self, lam: float):
        """(mat, u_L, N, H_target, M) at λ (SI); N is the load (load mode) or None."""
        lam = float(lam)
        p = self.param
        mat = self.mat
        if p in _MATERIAL_FIELDS:
            mat = mat.replace(**{p: lam})
        u_L = lam if p == "u_L" else self.u_L
        N = lam if p == "N" else self.N
        M = lam if p == "M_s" else (self.M_s if self.partial else mat.M_T)
        if not (u_L > 0 and math.isfinite(u_L)):
            raise ParameterError(f"parameter 'u_L' = {u_L!r} m/s is outside the allowed range > 0")
        if not self.volume and not (N > 0 and math.isfinite(N)):
            raise ParameterError(f"parameter 'N' = {N!r} Pa is outside the allowed range > 0")
        if not (0 < M <= mat.M_T * (1 + 1e-12)):
            raise ParameterError(f"parameter 'M_s' = {M!r} kg m-2 is outside the allowed range (0, M_T = {mat.M_T}]")
        H = None
        if self.volume:
            nu_m = lam if p == "nu_mean" else self.nu_mean
            if nu_m is not None:
                if not 0 < nu_m < mat.nu0:
                    raise ParameterError(f"parameter 'nu_mean' = {nu_m!r} is outside the allowed range "
                                         f"(0, nu0 = {mat.nu0})")
                H = M / (mat.rho_p * nu_m)
            else:
                H = self.H
                if not H > 0:
                    raise ParameterError(f"parameter 'H' = {H!r} m is outside the allowed range > 0")
        return mat, u_L, N, H, M

    def problem(self, lam: float) -> "steady._Problem":
        """The steady solver's problem object at λ (cached for a few values)."""
        key = float(lam)
        pr = self._cache.get(key)
        if pr is None:
            mat, u_L, N, H, M = self.config(key)
            pr = steady._Problem(mat, self.physics, self.K, M, N if N is not None else 1.0, u_L, self.bottom,
                                 self.volume, H)
            if len(self._cache) > 8:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = pr
        return pr

    # ------------------------------------------------------------------------------ equations
    def split(self, z):
        """(u, w, s) views of z (s = None in load mode)."""
        K = self.K
        return z[0:2 * K:2], z[1:2 * K:2], (z[2 * K] if self.volume else None)

    def pack(self, u, w, s=None):
        """z from cell velocities u (m/s), ln T and (volume mode) s = ln N."""
        z = np.empty(self.n)
        z[0:2 * self.K:2] = u
        z[1:2 * self.K:2] = w
        if self.volume:
            if s is None:
                raise ValueError("constant volume: give s = ln N")
            z[2 * self.K] = s
        return z

    def load(self, z, lam) -> float:
        """Load N (Pa) of the state z at λ."""
        if self.volume:
            return math.exp(z[2 * self.K])
        return self.problem(lam).N

    def G(self, z, lam):
        """(G, ok): the residual vector and the operator's success flag (its D holds the state)."""
        pr = self.problem(lam)
        u, w, s = self.split(z)
        u = np.ascontiguousarray(u)
        w = np.ascontiguousarray(w)
        N = self.load(z, lam)
        du = np.empty(self.K)
        dw = np.empty(self.K)
        ok = op.evaluate(u, w, pr.dm, N, 0.0, pr.u_L, 0.0, pr.P, du, dw, pr.D)
        g = np.empty(self.n)
        g[0:2 * self.K:2] = du
        g[1:2 * self.K:2] = dw
        if self.volume:
            g[2 * self.K] = Diagnostics(pr.D, self.K).H - pr.H_target
        return g, bool(ok)

    def linearise(self, z, lam) -> Linearisation | None:
        """∂G/∂z at (z, λ): the operator's block-tridiagonal J in banded storage and, in volume
        mode, the border of the height constraint (exact row, one-sided ∂F/∂s as the steady
        solver). None if the operator fails there."""
        pr = self.problem(lam)
        K = self.K
        u, w, s = self.split(z)
        u = np.ascontiguousarray(u)
        w = np.ascontiguousarray(w)
        N = self.load(z, lam)
        # central differences where the steady solver uses them (layers over a locked layer)
        jac = steady.block_jacobian_central if pr.central else block_jacobian
        J, F = jac(u, w, pr.dm, N, 0.0, pr.u_L, 0.0, pr.P, pr.D, pr.uscale)
        if Diagnostics(pr.D, K).failed:
            return None
        ab = -steady._banded_newton_matrix(J, 0.0)
        if not np.all(np.isfinite(ab)):
            return None
        G = np.empty(self.n)
        G[0:2 * K:2] = F[0]
        G[1:2 * K:2] = F[1]
        if self.volume:
            c = np.empty(2 * K)
            H, dHs = steady._height_row(pr.D, pr.dm, N, pr.P, c)
            G[2 * K] = H - pr.H_target
            h = 1e-7
            zp = z.copy()
            zp[2 * K] += h
            gp, _ = self.G(zp, lam)
            Bs = ((gp[:2 * K] - G[:2 * K]) / h).reshape(-1, 1)
            Cs = c.reshape(1, -1)
            Ds = np.array([[dHs]])
            self.G(z, lam)  # leave the base state in D
        else:
            Bs = np.zeros((2 * K, 0))
            Cs = np.zeros((0, 2 * K))
            Ds = np.zeros((0, 0))
        return Linearisation(ab, Bs, Cs, Ds, G)

    def solve(self, lin: Linearisation, r, extra_cols=None, extra_rows=None, extra_corner=None, q=None):
        """Solve ∂G/∂z-bordered systems. Without extras: ∂G/∂z y = r. With extras (columns
        (n, m), rows (m, n), corner (m, m), right side q): the system bordered once more,
        [∂G/∂z cols; rows corner] [y; y'] = [r; q]. Returns (y, y') or None."""
        K = self.K
        n2 = 2 * K
        nb = self.nb
        m = 0 if extra_cols is None else extra_cols.shape[1]
        r2 = r.reshape(self.n, -1)
        k = r2.shape[1]
        B = np.zeros((n2, nb + m))
        C = np.zeros((nb + m, n2))
        Dc = np.zeros((nb + m, nb + m))
        if nb:
            B[:, :nb] = lin.Bs
            C[:nb, :] = lin.Cs
            Dc[:nb, :nb] = lin.Ds
        if m:
            B[:, nb:] = extra_cols[:n2]
            C[nb:, :] = extra_rows[:, :n2]
            Dc[nb:, nb:] = extra_corner
            if nb:
                Dc[:nb, nb:] = extra_cols[n2:]
                Dc[nb:, :nb] = extra_rows[:, n2:]
        rr = r2[:n2]
        qq = np.zeros((nb + m, k))
        if nb:
            qq[:nb] = r2[n2:]
        if m:
            qq[nb:] = np.asarray(q, float).reshape(m, k)
        sol = bordered_solve(lin.ab, B, C, Dc, rr, qq)
        if sol is None:
            return None
        x, y = sol
        full = np.concatenate([x, y[:nb]], axis=0)
        return full, y[nb:]

    def factor(self, lin: Linearisation) -> Factored:
        """LU factors of ∂G/∂z for repeated solves (chord steps of the branch search)."""
        return Factored(lin)

    def G_lambda(self, z, lam, G0=None):
        """∂G/∂λ by a one-sided difference, step 1e-7 of max(|λ|, scale of λ)."""
        if G0 is None:
            G0, _ = self.G(z, lam)
        h = 1e-7 * max(abs(lam), self.lam_scale(lam))
        try:
            self.check(lam + h)
        except ParameterError:
            h = -h  # at the edge of the allowed range (e_w = 1): difference inwards
        g1, ok = self.G(z, lam + h)
        self.G(z, lam)
        return (g1 - G0) / h, ok

    def lam_scale(self, lam) -> float:
        """A scale of λ for differences and norms (its units)."""
        return max(abs(float(lam)), 1e-3)

    # ------------------------------------------------------------------------------ norms
    def weights(self, lam) -> np.ndarray:
        """Scale factors of z for norms: 1/u-scale on u (s/m), 1 on ln T and ln N."""
        pr = self.problem(lam)
        wz = np.ones(self.n)
        wz[0:2 * self.K:2] = 1.0 / pr.uscale
        return wz

    # ------------------------------------------------------------------------------ Newton at fixed λ
    def newton(self, z, lam, tol=1e-11, maxit=40):
        """Damped Newton at fixed λ from z; returns (z, converged, iterations). No
        pseudo-transient fallback: for a search from many starts a failure must be cheap."""
        z = z.copy()
        wz = self.weights(lam)
        prev = math.inf
        for it in range(1, maxit + 1):
            lin = self.linearise(z, lam)
            if lin is None:
                return z, False, it
            sol = self.solve(lin, -lin.G)
            if sol is None:
                return z, False, it
            dz = sol[0][:, 0]
            nrm = float(np.max(np.abs(dz * wz)))
            if not math.isfinite(nrm):
                return z, False, it
            w_step = float(np.max(np.abs(dz[1:2 * self.K:2])))
            damp = min(1.0, 3.0 / max(w_step, 1e-300))
            z = z + damp * dz
            if damp == 1.0 and nrm < tol:
                return z, self.G(z, lam)[1], it
            if damp == 1.0 and prev < 1e-8 and nrm > 0.25 * prev:
                return z, self.G(z, lam)[1], it  # round-off floor, as in steady._solve
            prev = nrm if damp == 1.0 else math.inf
        return z, False, maxit

    # ------------------------------------------------------------------------------ results
    def result(self, z, lam) -> "steady.SteadyResult":
        """The steady solver's result object for the state z at λ."""
        pr = self.problem(lam)
        u, w, s = self.split(z)
        if self.volume:
            pr.N = math.exp(s)
        r = steady._result(pr, np.ascontiguousarray(u), np.ascontiguousarray(w), True, 0, pr.mat)
        r.M_s = pr.M
        return r

    def diagnostics(self, z, lam) -> dict:
        """Scalars of the state z at λ (SI): S, N, H, M_s, slips, wall shear rates, the largest
        interior shear rate and admissibility margins (see :func:`admissible`)."""
        _, ok = self.G(z, lam)
        pr = self.problem(lam)
        K = self.K
        d = Diagnostics(pr.D, K)
        gam = d.dudy
        out = {
            "S": d.S, "N": d.N, "H": d.H, "M_s": float(pr.M),
            "slip_top": d.u_wall_top, "slip_bottom": float(pr.u_L - d.u_wall_bottom),
            "dudy_top": float(gam[0]), "dudy_bottom": float(gam[K]),
            "dudy_interior_max": float(np.max(gam[1:K])) if K > 1 else -math.inf,
            "u_L": float(pr.u_L), "ok": bool(ok),
        }
        return out


def margins(d: dict) -> dict:
    """Signed admissibility margins of a state's diagnostics (all > 0 for a physical forward
    shear): ``bottom`` = −∂u/∂y at the lower wall (1/s; 0 is the terminus of complete
    shearing, or the end of a partial-shearing curve), ``top`` = −∂u/∂y at the upper wall,
    ``interior`` = −max ∂u/∂y over the interior faces, ``slip_top`` and ``slip_bottom``
    (m/s, both ≥ 0 in forward shear)."""
    return {"bottom": -d["dudy_bottom"], "top": -d["dudy_top"], "interior": -d["dudy_interior_max"],
            "slip_top": d["slip_top"], "slip_bottom": d["slip_bottom"]}


def admissible(d: dict) -> bool:
    """True if the state of diagnostics d is a physical forward shear: the shear rate is ≤ 0
    on every face and both slips are ≥ 0 (the signs the steady equations assume)."""
    return all(v >= 0.0 for v in margins(d).values())
