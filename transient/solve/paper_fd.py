r"""A vertex-centred finite-difference solver of the paper's steady equations (3.1)–(3.7).

This is an *experiment*, not a production solver. It exists to test one hypothesis of
docs/model.md §11.1: that the paper's terminus of complete shearing, u_L/√(gd) ≈ 5.65 at ν̄ = 0.522
(figure 5a), is the grid-converged value (≈ 5.90 with the finite-volume operator of
:mod:`transient.operator`) shifted by first-order one-sided differences at the walls on the
paper's 11–31 grid points (§3.1: "11 grid points are used when only the stress and the
mean bulk density are required, but a 31-point grid is introduced whenever profiles …
are required").

What it solves. The same steady, fully developed physics as :mod:`transient.steady`
(docs/model.md §3, §4, §6), written in dimensional form on ``points`` equally spaced vertices
y_i = i h, h = H/(points − 1), i = 0 at the lower (driven) plate, i = points − 1 at the
upper plate — the layout of the paper's Y = y/Δ grid:

* normal stress (3.1): ρ_p f1(ν_i) T_i + N_f(ν_i) = σ_i with σ at the upper plate = N and
  σ_i − σ_{i+1} = g ρ_p h (ν_i + ν_{i+1})/2 (trapezoidal overburden);
* x-momentum (3.2): τ_{i+1/2} = τ_{i−1/2} at interior vertices, τ = μ_c du/dy − N_f sin φ
  (forward shear, du/dy < 0), face coefficients at the mean of the two vertices;
* PT energy (3.3): −(q_{i+1/2} − q_{i−1/2})/h + Π_i − I_i = 0 at interior vertices, with
  q = −κ dT/dy − ρ_p d T^{3/2} f4 dν/dy and Π_i the mean of μ_c (du/dy)² on the two faces;
* wall conditions (3.4)–(3.7) at the wall vertices: −μ_c du/dy = τ_wc + N_f (tan δ − sin φ)
  and (flux into the wall) = D − W, with du/dy, dT/dy, dν/dy from a one-sided difference of
  order ``wall_order``: 1 → (a_1 − a_0)/h (two points; the hypothesis), 2 → (−3a_0 + 4a_1 −
  a_2)/(2h) (three points; the control: with it the scheme converges to the finite-volume
  result).
* constant volume (H given, N unknown) or constant load (N given, H unknown); the mass
  ρ_p ∫ν dy (trapezoidal) equals M.

It is *not* the paper's code: the paper eliminates dν/dY with the derivative of (3.1) and
linearises by Picard iteration; how it differenced the walls is not stated. Only the wall
difference is varied here; everything else is second order.

Unknowns u_i, ln T_i, ln(ν0 − ν_i) and ln N (or ln H); Newton's method with a dense
finite-difference Jacobian (3·points + 1 unknowns; meant for points ≲ 81). A guess comes
from a :class:`transient.steady.SteadyResult` (:func:`guess_from_steady`), so the solver
is used by continuation from the finite-volume solution.

Units are SI throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..physics import closures as cl
from ..physics.params import Material

__all__ = ["FDResult", "solve", "guess_from_steady", "terminus"]

SQ3PI = math.sqrt(3.0) * math.pi


@dataclass
class FDResult:
    """A converged vertex solution (SI; arrays from the lower plate, i = 0, upwards)."""

    u_L: float
    N: float
    H: float
    S: float  # shear stress carried by the layer (magnitude), Pa
    y: np.ndarray
    u: np.ndarray
    T: np.ndarray
    nu: np.ndarray
    dudy_bottom: float  # the scheme's one-sided du/dy at the lower plate, 1/s
    points: int
    wall_order: int
    iterations: int
    x: np.ndarray  # the unknown vector, for continuation


class _FD:
    def __init__(self, mat: Material, points: int, wall_order: int, M: float,
                 N: float | None, H: float | None):
        if points < 4:
            raise ValueError(f"parameter 'points' = {points} is outside the allowed range >= 4")
        if wall_order not in (1, 2):
            raise ValueError(f"parameter 'wall_order' = {wall_order!r} must be 1 or 2")
        if (N is None) == (H is None):
            raise ValueError("give exactly one of N (load mode) or H (volume mode)")
        self.mat = mat
        self.n = points
        self.order = wall_order
        self.M = M
        self.N = N
        self.H = H
        self.volume = H is not None
        m = mat
        self.eta, self.alpha, self.nu0 = m.eta, m.alpha, m.nu0
        self.rho, self.d = m.rho_p, m.d

    def nf(self, nu):
        return cl.Nf(nu, self.mat.Fr, self.mat.n, self.nu0, self.mat.nu_min, self.mat.m_onset)

    def grad0(self, a, h):
        if self.order == 1:
            return (a[1] - a[0]) / h
        return (-3.0 * a[0] + 4.0 * a[1] - a[2]) / (2.0 * h)

    def gradt(self, a, h):
        if self.order == 1:
            return (a[-1] - a[-2]) / h
        return (3.0 * a[-1] - 4.0 * a[-2] + a[-3]) / (2.0 * h)

    def unpack(self, x):
        n = self.n
        u = x[:n]
        T = np.exp(x[n:2 * n])
        nu = self.nu0 - np.exp(x[2 * n:3 * n])
        if self.volume:
            N, H = math.exp(x[-1]), self.H
        else:
            N, H = self.N, math.exp(x[-1])
        return u, T, nu, N, H

    def residual(self, x, u_L, full=False):
        m = self.mat
        n = self.n
        rho, d, eta, nu0 = self.rho, self.d, self.eta, self.nu0
        u, T, nu, N, H = self.unpack(x)
        h = H / (n - 1)
        g = m.g
        sinphi, tand = m.sin_phi, m.tan_delta
        ew, php = m.e_w, m.phi_prime
        # (3.1) normal stress with the trapezoidal overburden
        inc = g * rho * h * 0.5 * (nu[:-1] + nu[1:])
        sigma = N + np.concatenate([np.cumsum(inc[::-1])[::-1], [0.0]])
        nfv = self.nf(nu)
        Rn = np.log(rho * cl.f1(nu, eta, nu0) * T + nfv) - np.log(sigma)
        Rm = (rho * h * (nu.sum() - 0.5 * (nu[0] + nu[-1])) - self.M) / self.M
        # faces
        Tf = 0.5 * (T[:-1] + T[1:])
        nuf = 0.5 * (nu[:-1] + nu[1:])
        sTf = np.sqrt(Tf)
        gam = np.diff(u) / h
        muf = rho * d * sTf * cl.f2(nuf, eta, self.alpha, nu0)
        tau = muf * gam - self.nf(nuf) * sinphi
        qf = (-rho * d * sTf * cl.f3(nuf, eta, nu0) * np.diff(T) / h
              - rho * d * Tf * sTf * cl.f4(nuf, eta, nu0) * np.diff(nu) / h)
        sT = np.sqrt(T)
        diss = rho * cl.f5(nu, eta, nu0) * T * sT / d
        Escale = N * max(u_L, 1e-6)
        Ru = np.empty(n)
        RT = np.empty(n)
        Ru[1:-1] = (tau[1:] - tau[:-1]) / N
        Pi = 0.5 * (muf[:-1] * gam[:-1] ** 2 + muf[1:] * gam[1:] ** 2)
        RT[1:-1] = (-(qf[1:] - qf[:-1]) / h + Pi - diss[1:-1]) * h / Escale
        # walls (3.4)–(3.7)
        wall = {}
        for top in (False, True):
            i = -1 if top else 0
            G = self.gradt if top else self.grad0
            Gu, GT, Gn = G(u, h), G(T, h), G(nu, h)
            nw, Tw, sw = nu[i], T[i], sT[i]
            g0w = cl.g0(nw, nu0)
            mu = rho * d * sw * cl.f2(nw, eta, self.alpha, nu0)
            Cw = php * SQ3PI / 6.0 * (nw / nu0) * g0w * rho * sw
            slip = u[i] if top else u_L - u[i]
            q = -rho * d * sw * cl.f3(nw, eta, nu0) * GT - rho * d * Tw * sw * cl.f4(nw, eta, nu0) * Gn
            Dw = SQ3PI / 4.0 * (1.0 - ew * ew) * (nw / nu0) * g0w * rho * Tw * sw
            Ww = Cw * slip * slip
            Ru[i] = (-mu * Gu - (Cw * slip + nfv[i] * (tand - sinphi))) / N
            into_wall = q if top else -q
            RT[i] = (into_wall - (Dw - Ww)) / Escale
            key = "top" if top else "bottom"
            wall.update({f"dudy_{key}": Gu, f"q_{key}": q, f"D_{key}": Dw, f"W_{key}": Ww})
        R = np.concatenate([Ru, RT, Rn, [Rm]])
        if full:
            S = -(tau.mean())
            return R, {"N": N, "H": H, "S": S, "u": u, "T": T, "nu": nu, "h": h, **wall}
        return R

    def jacobian(self, x, u_L, R0):
        n = self.n
        J = np.empty((R0.size, x.size))
        for j in range(x.size):
            if j < n:
                hj = 1e-7 * max(abs(x[j]), u_L)
            else:
                hj = 1e-7 * max(abs(x[j]), 1.0)
            xp = x.copy()
            xp[j] += hj
            J[:, j] = (self.residual(xp, u_L) - R0) / (xp[j] - x[j])
        return J


def guess_from_steady(mat: Material, res, points: int, *, volume: bool = True) -> np.ndarray:
    """Unknown vector interpolated from a finite-volume :class:`~transient.steady.SteadyResult`."""
    H = res.H
    y = np.linspace(0.0, H, points)
    yc = np.concatenate([[0.0], res.y[::-1], [H]])
    w = res.wall
    uc = np.concatenate([[w["u_bottom"]], res.u[::-1], [w["u_top"]]])
    Tc = np.concatenate([[w["T_bottom"]], res.T[::-1], [w["T_top"]]])
    nuc = np.concatenate([[res.nu[-1]], res.nu[::-1], [res.nu[0]]])
    u = np.interp(y, yc, uc)
    T = np.exp(np.interp(y, yc, np.log(Tc)))
    nu = np.interp(y, yc, nuc)
    last = math.log(res.N) if volume else math.log(H)
    return np.concatenate([u, np.log(T), np.log(mat.nu0 - nu), [last]])


def solve(mat: Material, u_L: float, *, guess: np.ndarray, points: int = 11, wall_order: int = 1,
          nu_mean: float | None = None, N: float | None = None, M: float | None = None,
          tol: float = 1e-11, maxit: int = 60) -> FDResult:
    """Steady complete shearing on ``points`` vertices (constant volume: ``nu_mean``; or load ``N``).

    ``guess`` is an unknown vector with the same number of points (from
    :func:`guess_from_steady` or the ``x`` of an earlier :class:`FDResult`). Raises
    RuntimeError if Newton's method does not converge.
    """
    M = mat.M_T if M is None else M
    H = M / (mat.rho_p * nu_mean) if nu_mean is not None else None
    fd = _FD(mat, points, wall_order, M, N, H)
    x = np.array(guess, dtype=float)
    if x.size != 3 * points + 1:
        raise ValueError(f"guess has {x.size} unknowns, expected {3 * points + 1}")
    for it in range(1, maxit + 1):
        R = fd.residual(x, u_L)
        J = fd.jacobian(x, u_L, R)
        dx = np.linalg.solve(J, -R)
        n = points
        big = max(np.max(np.abs(dx[n:])), 1e-300)
        lam = min(1.0, 1.0 / big)  # at most a factor e in T, ν0 − ν, N or H per step
        x = x + lam * dx
        if not np.all(np.isfinite(x)):
            break
        if lam == 1.0 and max(np.max(np.abs(dx[:n])) / u_L, big) < tol:
            R, info = fd.residual(x, u_L, full=True)
            y = np.linspace(0.0, info["H"], points)
            return FDResult(u_L=u_L, N=info["N"], H=info["H"], S=info["S"], y=y, u=info["u"].copy(),
                            T=info["T"].copy(), nu=info["nu"].copy(), dudy_bottom=info["dudy_bottom"],
                            points=points, wall_order=wall_order, iterations=it, x=x.copy())
    raise RuntimeError(f"paper_fd: Newton did not converge at u_L = {u_L} m/s ({points} points)")


def terminus(mat: Material, nu_mean: float, *, points: int = 11, wall_order: int = 1,
             fv_points: int = 41, start: dict | None = None,
             bracket: tuple[float, float] = (0.85, 1.15)) -> dict:
    """Least u_L (m/s) of complete shearing (du/dy = 0 at the lower plate) with this scheme.

    Starts from the finite-volume terminus ``start`` (a :func:`transient.steady.terminus`
    result for the same material and ν̄; computed on ``fv_points`` cells if not given) and
    brackets the root within ``bracket`` times it, by continuation. Returns uL_min (m/s),
    N (Pa), S (Pa) and the finite-volume value it started from.
    """
    from . import steady

    fv = start if start is not None else steady.terminus(mat, nu_mean, points=fv_points)
    u0 = fv["uL_min"]
    H = mat.M_T / (mat.rho_p * nu_mean)
    x0 = guess_from_steady(mat, fv["result"], points, volume=True)
    state = {"x": x0}

    def G(uL):
        r = solve(mat, uL, guess=state["x"], points=points, wall_order=wall_order, nu_mean=nu_mean)
        state["x"] = r.x
        state["r"] = r
        return r.dudy_bottom

    lo, hi = bracket[0] * u0, bracket[1] * u0
    # walk from the finite-volume terminus to each end of the bracket by continuation
    g0v = G(u0)
    x_mid = state["x"]
    steps = np.linspace(u0, hi if g0v > 0 else lo, 6)[1:]
    found = None
    prev = u0
    for s in steps:
        gs = G(s)
        if (gs > 0) != (g0v > 0):
            found = (prev, s) if prev < s else (s, prev)
            break
        prev = s
    if found is None:
        state["x"] = x_mid
        raise RuntimeError(f"paper_fd terminus not bracketed in {lo:.4g}…{hi:.4g} m/s")
    a, b = found
    uL = brentq(G, a, b, xtol=1e-9 * u0, rtol=1e-12)
    r = solve(mat, uL, guess=state["x"], points=points, wall_order=wall_order, nu_mean=nu_mean)
    return {"uL_min": uL, "N": r.N, "S": r.S, "H": H, "points": points, "wall_order": wall_order,
            "fv_uL_min": u0, "result": r}
