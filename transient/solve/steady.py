"""Steady fully developed plane shear: the paper's §3 boundary-value problem.

The steady state is the zero of the same finite-volume operator the transient solver
integrates (:mod:`transient.operator`), with the Coulomb signs fixed to the physical
branch of forward shear instead of smoothed. It is found by Newton's method on the
block-tridiagonal system (banded LU, :func:`scipy.linalg.solve_banded`), falling back to
pseudo-transient continuation when Newton alone does not converge from the guess.
Sharing the operator is deliberate: the cross-check then isolates the time integration,
the steady-state detection and the yield dynamics, while the discretisation itself is
checked by the analytic limit, grid convergence and the paper's numbers.

At constant volume the load N is one more unknown, s = ln N, with one more equation, the
height H(ln T, N) = Σ Δm/(ρ_p ν_j) = H_target, and the rates are those of the load-mode
operator at that N. The operator's own volume mode has the same zeros: its temperature
rates are a_j + b_j Ṅ (a_j the load-mode rate, b_j the compression coupling) with
Ṅ = Σ ω_j ρ_p f1_j a_j / Σ ω_j (1 − ρ_p f1_j b_j) from dH/dt = 0, ω_j = 1/(ν_j² ∂σ/∂ν) > 0;
if all of them vanish then Ṅ Σ ω_j = 0, so Ṅ = 0 and every a_j = 0, and conversely; the
momentum rates are the same function of (u, ln T, N) in both modes, and its N is the root
of the same height equation. The Newton matrix is the load-mode banded one bordered by
the column ∂F/∂s and the row ∂H/∂(ln T, s), solved with one banded factorisation, two
right-hand sides and a scalar Schur complement: O(K) work per iteration instead of the
2K evaluations and O(K³) LU of a dense finite-difference Jacobian (the former volume
mode; timings in docs/performance.md §2). After every step s is re-solved from the height, so each
iterate holds H = H_target exactly (see :func:`_solve`).

``points`` is the number of cells (finite volumes of equal mass); quantities are SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_banded
from scipy.optimize import brentq

from ..discrete import operator as op
from ..physics.closures import f1, f1_s, f2, f5, Nf
from ..discrete.jacobian import block_jacobian, du_step
from ..discrete.layout import Diagnostics, cell_T, cell_nu
from ..discrete.operator import evaluate
from ..discrete.normal_stress import dsigma_dnu, load_for_height
from ..physics.compiled import jit
from .errors import NoSolution  # noqa: F401  (raised here; part of this module's interface)
from ..discrete.parameters import param_vector
from ..physics.switches import STEADY_PHYSICS, Physics
from ..physics.params import Material




@dataclass
class SteadyResult:
    """A steady state (SI). Profiles are cell-centred, ordered from the upper plate down."""

    S: float  # shear stress on the upper plate, Pa
    N: float  # normal load, Pa
    H: float  # height of the sample (locked layer + shear layer), m
    M_T: float  # total mass per area, kg/m²
    M_s: float  # shearing mass per area, kg/m²
    Delta: float  # shear-layer thickness, m
    nu_mean: float
    u_L: float
    converged: bool
    y: np.ndarray = field(repr=False)  # height above the bottom of the shear layer, m
    u: np.ndarray = field(repr=False)
    T: np.ndarray = field(repr=False)
    nu: np.ndarray = field(repr=False)
    pc_ratio: np.ndarray = field(repr=False)  # p_c / σ_yy
    wall: dict = field(default_factory=dict, repr=False)
    w: np.ndarray = field(default=None, repr=False)  # ln T, for continuation
    points: int = 0
    iterations: int = 0

    def as_json(self) -> dict:
        keys = ("S", "N", "H", "M_T", "M_s", "Delta", "nu_mean", "u_L", "converged")
        out = {k: (bool(getattr(self, k)) if k == "converged" else float(getattr(self, k))) for k in keys}
        out["points"] = self.points
        out["wall"] = {k: float(v) for k, v in self.wall.items()}
        return out


# ----------------------------------------------------------------------------------
# analytic limit (3.10)–(3.13): g = 0, e_w = 1, no slip

def analytic_limit(mat: Material, u_L: float, *, N: float | None = None, H: float | None = None,
                   M: float | None = None) -> dict:
    """Uniform state of the paper's analytic limit (g = 0, e_w = 1, no slip), SI.

    Give N (load mode; M defaults to M_T) or H (volume mode). Returns ν, T (m²/s²), S, N,
    H and S/N from (3.10)–(3.13): T = (d γ)² f2/f5 with γ = u_L/H, ρ_p f1 T + N_f = N.
    """
    M = mat.M_T if M is None else M
    eta, a, nu0 = mat.eta, mat.alpha, mat.nu0

    def T_of(nu, Hh):
        gam = u_L / Hh
        return (mat.d * gam) ** 2 * f2(nu, eta, a, nu0) / f5(nu, eta, nu0)

    def nf(nu):
        return Nf(nu, mat.Fr, mat.n, nu0, mat.nu_min, mat.m_onset)

    if N is not None:
        def F(nu):
            Hh = M / (mat.rho_p * nu)
            return math.log(mat.rho_p * f1(nu, eta, nu0) * T_of(nu, Hh) + nf(nu)) - math.log(N)
        nu = brentq(F, 1e-6, nu0 * (1 - 1e-15), xtol=1e-15, rtol=1e-15)
        H = M / (mat.rho_p * nu)
    elif H is not None:
        nu = M / (mat.rho_p * H)
        if not 0 < nu < nu0:
            raise NoSolution(f"mean solids fraction {nu:.4g} outside (0, nu0)")
        N = mat.rho_p * f1(nu, eta, nu0) * T_of(nu, H) + nf(nu)
    else:
        raise ValueError("give N or H")
    T = T_of(nu, H)
    gam = u_L / H
    S = mat.rho_p * mat.d * math.sqrt(T) * f2(nu, eta, a, nu0) * gam + nf(nu) * mat.sin_phi
    return {"nu": nu, "T": T, "S": S, "N": N, "H": H, "S_over_N": S / N, "M": M}


# ----------------------------------------------------------------------------------
# Newton / pseudo-transient continuation on the discrete steady equations

@jit
def _height_row(D, dm, N, P, c):
    """Height H = Σ Δm/(ρ_p ν_j) (m) of the state last evaluated into D, its derivatives
    c[2j+1] = ∂H/∂ln T_j (m; c[2j] = ∂H/∂u_j = 0, interleaved like the banded unknowns),
    returned with ∂H/∂ln N (m). ν_j solves p_c(ν, T_j) + N_f(ν) = N + g m_j, so
    ∂ν/∂ln T = −ρ_p f1 T/σ_ν and ∂ν/∂ln N = N/σ_ν with σ_ν = ∂(p_c + N_f)/∂ν; exact, so
    the bordered Newton keeps its quadratic convergence in the height constraint."""
    K = c.size // 2
    rho = P[op.RHO]
    H = 0.0
    dHs = 0.0
    nus = cell_nu(D, K)
    Ts = cell_T(D, K)
    for j in range(K):
        nu = nus[j]
        T = Ts[j]
        sig_nu = dsigma_dnu(nu, T, P)
        dH_dnu = -dm / (rho * nu * nu)
        H += dm / (rho * nu)
        c[2 * j] = 0.0
        c[2 * j + 1] = dH_dnu * (-rho * f1_s(nu, P[op.ETA], P[op.NU0]) * T / sig_nu)
        dHs += dH_dnu * N / sig_nu
    return H, dHs


@jit
def block_jacobian_central(u, w, dm, N, Ndot, Ub, Ut, P, D, uscale):
    """The block-tridiagonal Jacobian of :func:`transient.discrete.jacobian.block_jacobian`
    (same layout, steps and colouring) by central differences: 12 evaluations instead of 6,
    truncation error O(h²) instead of O(h).

    Why: in ln T the one-sided difference has the relative error h/2 ≈ 5e-7 (T = e^w, so
    the second derivative of the conduction term is as large as the first). A thin shear
    layer on a fine grid (0.2 % of M_T on 71 cells: cells 3e-7 m thick) has a Newton matrix
    of condition number ~1e8, and that error then makes the Newton step wrong by O(1):
    Newton stagnates at |F| ~ 1e4 1/s, the pseudo-transient fallback runs its 2000 steps
    and fails too (glass, 160 Pa, from rest to 0.25 m/s: 50 such failures, 87 of the 91 s
    at 71 cells). With central differences the same solve converges in 4 iterations."""
    K = u.size
    F = np.empty((2, K))
    Fp = np.empty((2, K))
    Fm = np.empty((2, K))
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)
    J = np.zeros((2, 2, K, 3))
    up = u.copy()
    wp = w.copy()
    um = u.copy()
    wm = w.copy()
    nub = cell_nu(D, K).copy()
    hs = np.zeros(K)
    for v in range(2):
        for r in range(3):
            for j in range(r, K, 3):
                if v == 0:
                    h = du_step(u, j, uscale, dm, nub[j], P)
                    up[j] = u[j] + h
                    um[j] = u[j] - h
                    hs[j] = up[j] - um[j]
                else:
                    h = 1e-7 * max(abs(w[j]), 1.0)
                    wp[j] = w[j] + h
                    wm[j] = w[j] - h
                    hs[j] = wp[j] - wm[j]
            evaluate(up, wp, dm, N, Ndot, Ub, Ut, P, Fp[0], Fp[1], D)
            evaluate(um, wm, dm, N, Ndot, Ub, Ut, P, Fm[0], Fm[1], D)
            for j in range(r, K, 3):
                for i in range(max(j - 1, 0), min(j + 2, K)):
                    for vi in range(2):
                        J[vi, v, i, j - i + 1] = (Fp[vi, i] - Fm[vi, i]) / hs[j]
                if v == 0:
                    up[j] = u[j]
                    um[j] = u[j]
                else:
                    wp[j] = w[j]
                    wm[j] = w[j]
    evaluate(u, w, dm, N, Ndot, Ub, Ut, P, F[0], F[1], D)  # leave D for the base state
    return J, F


@jit
def _banded_newton_matrix(J, inv_dt):
    """inv_dt·I − J (inv_dt in 1/s) in LAPACK banded storage (l = u = 3) of the interleaved
    unknowns [u0, w0, u1, w1, …] (J the blocks of :func:`block_jacobian`: J[vi, vj, i, k] =
    ∂F_vi[i]/∂x_vj[i+k−1], so row 2i+vi, column 2j+vj sits at band row 3 + rows − cols)."""
    K = J.shape[2]
    ab = np.zeros((7, 2 * K))
    for vi in range(2):
        for vj in range(2):
            for i in range(K):
                for k in range(3):
                    j = i + k - 1
                    if 0 <= j < K:
                        r = 2 * i + vi
                        c = 2 * j + vj
                        ab[3 + r - c, c] = -J[vi, vj, i, k]
    for c in range(2 * K):
        ab[3, c] += inv_dt
    return ab


class _Problem:
    """The discrete steady equations for one configuration (mass M in K cells).

    Load mode: unknowns (u, ln T) per cell at the load N (Pa). Volume mode (H_target, m,
    given): one more unknown s = ln N and the equation H = H_target; ``N`` is then only the
    first guess (:func:`solve_layer` puts the solved load in it for the result). In both modes the operator
    is evaluated in its load mode (``P``) at the current N: at a steady state the two modes
    have the same discrete equations (module docstring)."""

    def __init__(self, mat, physics, K, M, N, u_L, bottom, volume, H_target):
        self.mat = mat
        self.K = K
        self.M = M
        self.dm = M / K
        self.N = N
        self.u_L = u_L
        self.volume = volume
        self.H_target = H_target
        self.P = param_vector(mat, physics, bottom=bottom)
        self.D = op.new_diag(K)
        self.uscale = max(u_L, 1e-3)
        # central-difference Jacobian (see block_jacobian_central): always for a layer over a
        # locked one (thin layers, cells of 1e-7 m: the one-sided Jacobian makes Newton
        # diverge at 101+ cells and converge only linearly at 41), and switched on by _solve
        # for complete shearing when Newton with the one-sided one stops contracting (there
        # it is not needed at 41 cells and would cost 1.5x per solve)
        self.central = bottom == "interface"

    def F(self, u, w):
        """Rates (du, dw) at the load self.N and the operator's success flag."""
        du = np.empty(self.K)
        dw = np.empty(self.K)
        ok = op.evaluate(u, w, self.dm, self.N, 0.0, self.u_L, 0.0, self.P, du, dw, self.D)
        return du, dw, ok

    def F_at(self, u, w, s):
        """Rates (du, dw) and success flag at the load N = exp(s) Pa (volume mode's unknown)."""
        du = np.empty(self.K)
        dw = np.empty(self.K)
        ok = op.evaluate(u, w, self.dm, math.exp(s), 0.0, self.u_L, 0.0, self.P, du, dw, self.D)
        return du, dw, ok

    def project(self, w, s):
        """(ln N, ok): the ln N that holds H = H_target at the temperatures exp(w), from s."""
        return load_for_height(np.exp(w), self.dm, s, self.P, self.H_target, np.empty(self.K))

    def step(self, u, w, inv_dt, s=None):
        """Newton (inv_dt = 0, 1/s) or linearly implicit Euler (inv_dt > 0) correction and F.

        Load mode: returns ((δu, δw), F). Volume mode (s = ln N given): ((δu, δw, δs), F)
        from the bordered system

            [inv_dt − J   −∂F/∂s ] [δx]   [ F            ]
            [ ∂H/∂x        ∂H/∂s ] [δs] = [ H_target − H ]

        with x = (u, ln T) interleaved. The height row gets no inv_dt: under pseudo-transient
        continuation it stays an algebraic constraint, re-linearised at every step, as in the
        transient constant-volume cell where N follows from the held height at every instant.
        (The pseudo-time path differs from the operator's volume-mode ODE, which also carries
        the compression term of dN/dt in the energy rates; the end point is the same zero.)
        """
        K = self.K
        N = self.N if s is None else math.exp(s)
        jac = block_jacobian_central if self.central else block_jacobian
        J, F = jac(u, w, self.dm, N, 0.0, self.u_L, 0.0, self.P, self.D, self.uscale)
        ab = _banded_newton_matrix(J, inv_dt)
        if not np.all(np.isfinite(ab)):
            return None, F
        rhs = np.empty((2 * K, 2 if s is not None else 1))
        rhs[0::2, 0] = F[0]
        rhs[1::2, 0] = F[1]
        if s is not None:
            # height row from the base state (D holds it after block_jacobian), before the
            # extra evaluation below overwrites D
            c = np.empty(2 * K)
            H, dHs = _height_row(self.D, self.dm, N, self.P, c)
            # the border column ∂F/∂s by a one-sided difference (same step as the ln T
            # columns of block_jacobian)
            h = 1e-7
            dup, dwp, _ = self.F_at(u, w, s + h)
            rhs[0::2, 1] = (dup - F[0]) / h
            rhs[1::2, 1] = (dwp - F[1]) / h
        if not np.all(np.isfinite(rhs)):
            return None, F
        try:
            y = solve_banded((3, 3), ab, rhs, check_finite=False)
        except (ValueError, np.linalg.LinAlgError):
            return None, F
        if s is None:
            x = y[:, 0]
            return (x[0::2], x[1::2]), F
        # δx = y1 + y2 δs, and the height row fixes δs (scalar Schur complement)
        y1, y2 = y[:, 0], y[:, 1]
        den = dHs + c @ y2
        ds = (self.H_target - H - c @ y1) / den if den != 0.0 else math.nan
        if not math.isfinite(ds):
            return None, F
        x = y1 + ds * y2
        return (x[0::2], x[1::2], ds), F

    def norm(self, du, dw, ds=0.0):
        return max(np.max(np.abs(du)) / self.uscale, np.max(np.abs(dw)), abs(ds))


def _solve(prob: _Problem, u, w, tol=1e-11, maxit=60, s=None):
    """Damped Newton; on failure pseudo-transient continuation from the same guess.

    s = ln N (volume mode, the extra unknown) or None (load mode). Returns
    (u, w, s, converged, iterations). In volume mode s is eliminated nonlinearly: after
    every step it is re-solved from the height at the new temperatures (started from the
    bordered system's linear prediction), so every iterate holds H = H_target and the
    iteration is Newton on the reduced equations F(x, s(x)) = 0, like the dense-Jacobian
    iteration it replaces. Without this a guess far from the solution (u_L near the
    terminus, ν̄ = 0.5) can pull ln N far from the constraint and Newton wanders (measured:
    no convergence in 60 iterations for glass at ν̄ = 0.5, u_L = 0.6 m/s, 41 cells, against
    17 iterations with it); the bordered row still supplies the exact ds/dx to the step."""
    vol = s is not None
    u0, w0, s0 = u.copy(), w.copy(), s
    it_total = 0
    hok = True  # the last height solve converged (volume mode)
    if vol:
        s, hok = prob.project(w, s)
    # pure Newton with step-size control on the natural norm; three full steps in a row that
    # do not halve the step mean the one-sided Jacobian is too inexact for this matrix's
    # conditioning (block_jacobian_central): the rest of the solve uses central differences
    ok = False
    prev_nrm = math.inf
    slow = 0
    for it in range(maxit):
        it_total += 1
        st, F = prob.step(u, w, 0.0, s)
        if st is None:
            break
        du, dw = st[0], st[1]
        ds = st[2] if vol else 0.0
        nrm = prob.norm(du, dw, ds)
        if not math.isfinite(nrm):
            break
        lam = min(1.0, 3.0 / max(np.max(np.abs(dw)), 1e-300))
        u = u + lam * du
        w = w + lam * dw
        if vol:
            s, hok = prob.project(w, s + lam * ds)
        if nrm * lam < tol and lam == 1.0:
            ok = True
            break
        # round-off floor: full steps below 1e-8 that no longer shrink (friction-dominated
        # layers, where tau is a small difference of large N_f terms, stall near 1e-10)
        if lam == 1.0 and prev_nrm < 1e-8 and nrm > 0.25 * prev_nrm:
            ok = True
            break
        slow = slow + 1 if (lam == 1.0 and nrm > 0.5 * prev_nrm) else 0
        if slow >= 3 and not prob.central:
            prob.central = True
            slow = 0
        prev_nrm = nrm if lam == 1.0 else math.inf
    if ok and hok:
        _, _, eok = prob.F_at(u, w, s) if vol else prob.F(u, w)
        if eok:
            return u, w, s, True, it_total
    # pseudo-transient continuation (implicit Euler with a growing step) from the guess
    u, w, s = u0.copy(), w0.copy(), s0
    if vol:
        s, _ = prob.project(w, s)  # a failure here shows up in the first step's check
    inv_dt = 1e3
    for it in range(2000):
        it_total += 1
        st, F = prob.step(u, w, inv_dt, s)
        if st is None or not (np.all(np.isfinite(st[0])) and np.all(np.isfinite(st[1]))):
            inv_dt *= 10.0
            if inv_dt > 1e14:
                break
            continue
        du, dw = st[0], st[1]
        ds = st[2] if vol else 0.0
        if np.max(np.abs(dw)) > 1.0:
            inv_dt *= 4.0
            continue
        un, wn = u + du, w + dw
        if vol:
            sn, hok = prob.project(wn, s + ds)
            eok = hok and prob.F_at(un, wn, sn)[2]
        else:
            _, _, eok = prob.F(un, wn)
        if not eok:
            inv_dt *= 4.0
            continue
        u, w = un, wn
        if vol:
            s = sn
        nrm = prob.norm(du, dw, ds)
        inv_dt = inv_dt / 3.0
        if inv_dt < 1e-12:
            inv_dt = 0.0
        if inv_dt == 0.0 and nrm < tol:
            return u, w, s, True, it_total
    return u, w, s, False, it_total


def _guess(mat: Material, physics: Physics, K: int, M: float, N: float, u_L: float, H: float | None):
    """Uniform-temperature guess from the analytic limit at the mean overburden, linear u."""
    g = mat.g if physics.gravity else 0.0
    sig = N + 0.5 * g * M
    try:
        if H is not None:
            al = analytic_limit(mat, u_L, H=H, M=M)
        else:
            al = analytic_limit(mat, u_L, N=sig, M=M)
        T = al["T"]
    except Exception:
        T = (0.1 * u_L) ** 2
    T = max(T, 1e-8)
    frac = (np.arange(K) + 0.5) / K  # from the top (0) to the bottom (1)
    u = u_L * (0.1 + 0.8 * frac)
    w = np.full(K, math.log(T))
    return u, w


def _result(prob: _Problem, u, w, ok, its, mat: Material) -> SteadyResult:
    du, dw, eok = prob.F(u, w)
    K = prob.K
    d = Diagnostics(prob.D, K)
    sig = d.N + mat.g * (np.arange(K) + 0.5) * prob.dm * (prob.P[op.GRAV] > 0)
    wall = {
        "u_top": d.u_wall_top, "T_top": d.T_wall_top, "u_bottom": d.u_wall_bottom, "T_bottom": d.T_wall_bottom,
        "slip_top": d.u_wall_top, "slip_bottom": prob.u_L - d.u_wall_bottom,
        "dudy_bottom": float(d.dudy[K]), "dudy_top": float(d.dudy[0]),
        "q_top": float(d.q[0]), "q_bottom": float(d.q[K]),
        "D_top": d.D_top, "W_top": d.W_top, "D_bottom": d.D_bottom, "W_bottom": d.W_bottom,
        "tau_spread": float(np.ptp(d.tau)),
    }
    return SteadyResult(
        S=d.S, N=d.N, H=d.H, M_T=prob.M, M_s=prob.M, Delta=d.H, nu_mean=prob.M / (mat.rho_p * d.H), u_L=prob.u_L,
        converged=bool(ok and eok and np.all(np.isfinite(u)) and np.all(np.isfinite(w))),
        y=d.y.copy(), u=u.copy(), T=np.exp(w), nu=d.nu.copy(),
        pc_ratio=d.p_c / sig, wall=wall, w=w.copy(), points=K, iterations=its,
    )


def solve_layer(mat: Material, u_L: float, *, M: float, N: float | None = None, H: float | None = None,
                points: int = 41, physics: Physics = STEADY_PHYSICS, bottom: str = "plate",
                guess: SteadyResult | None = None, raise_on_failure: bool = True,
                bottom_conductance: float = 0.0) -> SteadyResult:
    """Steady shear of a layer of mass M (kg/m²) under the load N (Pa) or at the height H (m).

    bottom = "plate" for the driven lower plate, "interface" for the surface of a locked
    layer moving with it (partial shearing). With H given the load N is computed.
    bottom_conductance (kg/m³, with bottom="interface"): 0 for the wall-like interface;
    H_l > 0 for a conducting locked layer below, which draws the PT flux H_l T_w^{3/2}
    (:func:`transient.physics.locked_heat.interface_conductance`, docs/model.md §13).
    """
    if points < 3:
        raise ValueError(f"parameter 'points' = {points} is outside the allowed range >= 3")
    if u_L <= 0:
        raise NoSolution(f"steady shear needs u_L > 0 (got {u_L} m/s)")
    volume = H is not None
    if not volume and (N is None or N <= 0):
        raise ValueError(f"parameter 'N' = {N!r} Pa is outside the allowed range > 0")
    if volume:
        nu_m = M / (mat.rho_p * H)
        if not 0 < nu_m < mat.nu0:
            raise NoSolution(f"mean solids fraction {nu_m:.4f} is outside (0, nu0 = {mat.nu0})")
    K = points
    Nguess = N if N is not None else (guess.N if guess is not None else None)
    if Nguess is None and volume:
        al = analytic_limit(mat, u_L, H=H, M=M)
        Nguess = max(al["N"], 1.0)
    prob = _Problem(mat, physics, K, M, Nguess, u_L, bottom, volume, H)
    if bottom_conductance:
        if bottom != "interface" or not bottom_conductance > 0:
            raise ValueError("bottom_conductance > 0 (kg/m3) belongs to bottom='interface'")
        prob.P[op.COND_B] = float(bottom_conductance)
    if guess is not None and guess.points == K:
        u = guess.u * (u_L / guess.u_L)
        w = guess.w.copy()
    else:
        u, w = _guess(mat, physics, K, M, Nguess, u_L, H)
    s = math.log(Nguess) if volume else None
    u, w, s, ok, its = _solve(prob, u, w, s=s)
    if volume:
        # the reported state is the operator at the solved load: N was re-solved from the
        # height at the final temperatures, so H = H_target to round-off
        prob.N = math.exp(s)
    res = _result(prob, u, w, ok, its, mat)
    if raise_on_failure and not res.converged:
        raise NoSolution("the steady Newton iteration did not converge")
    return res


def solve_complete(mat: Material, u_L: float, *, N: float | None = None, H: float | None = None,
                   nu_mean: float | None = None, points: int = 41, physics: Physics = STEADY_PHYSICS,
                   guess: SteadyResult | None = None) -> SteadyResult:
    """Complete shearing of the whole sample M_T: constant load (N given) or constant volume
    (H or the mean solids fraction ν̄ given, N computed)."""
    if nu_mean is not None:
        if not 0 < nu_mean < mat.nu0:
            raise ValueError(f"parameter 'nu_mean' = {nu_mean} is outside the allowed range (0, nu0 = {mat.nu0})")
        H = mat.M_T / (mat.rho_p * nu_mean)
    return solve_layer(mat, u_L, M=mat.M_T, N=N, H=H, points=points, physics=physics, guess=guess)


# ----------------------------------------------------------------------------------
# terminus of complete shearing

def terminus(mat: Material, nu_mean: float, *, points: int = 41, physics: Physics = STEADY_PHYSICS,
             uL_start: float | None = None) -> dict:
    """Least u_L (m/s) for which complete shearing exists at mean solids fraction ν̄:
    the shear rate ∂u/∂y at the lower plate reaches zero there. Returns uL_min, N, S."""
    H = mat.M_T / (mat.rho_p * nu_mean)
    u = uL_start if uL_start is not None else 20.0 * mat.sqrt_gd
    cache: dict[float, SteadyResult] = {}
    last = [None]

    def G(uL):
        r = solve_layer(mat, uL, M=mat.M_T, H=H, points=points, physics=physics, guess=last[0],
                        raise_on_failure=True)
        last[0] = r
        cache[uL] = r
        return r.wall["dudy_bottom"]

    g_hi = G(u)
    if g_hi >= 0:
        raise NoSolution(f"complete shearing at nu_mean = {nu_mean} has a reversed shear rate even at u_L = {u:.3g} m/s")
    lo = u
    for _ in range(60):
        lo_new = lo * 0.85
        g_lo = G(lo_new)
        if g_lo >= 0:
            hi, lo = lo, lo_new
            break
        lo = lo_new
    else:
        raise NoSolution("terminus not bracketed")
    # continuation from the dense side keeps the guesses close
    uL = brentq(G, lo, hi, xtol=1e-10, rtol=1e-10)
    r = cache.get(uL) or solve_layer(mat, uL, M=mat.M_T, H=H, points=points, physics=physics, guess=last[0])
    return {"uL_min": uL, "nu_mean": nu_mean, "N": r.N, "S": r.S, "H": r.H, "M_T": mat.M_T,
            "converged": r.converged, "result": r}


def complete_curve(mat: Material, nu_mean: float, u_L, *, points: int = 24) -> dict:
    """Complete shearing at constant ν̄ (figures 3 and 4): N and S (Pa) at the speeds u_L (m/s),
    NaN below the terminus (reversed shear at the lower plate), and the terminus itself.

    Returns {"u_L", "N", "S" (arrays in the order of u_L), "uL_min", "N_min", "S_min"} (SI);
    solved from the highest speed down by continuation, the terminus by
    :func:`transient.terminus` started just above it.
    """
    u = np.asarray(u_L, float)
    N = np.full(u.size, np.nan)
    S = np.full(u.size, np.nan)
    r = None
    lowest = None
    for i in np.argsort(-u):
        try:
            rn = solve_complete(mat, float(u[i]), nu_mean=nu_mean, points=points, guess=r)
        except NoSolution:
            break
        if rn.wall["dudy_bottom"] >= 0:
            break
        r, lowest = rn, float(u[i])
        N[i], S[i] = rn.N, rn.S
    term = {"uL_min": math.nan, "N_min": math.nan, "S_min": math.nan}
    if lowest is not None:
        try:
            t = terminus(mat, nu_mean, points=points, uL_start=lowest)
            term = {"uL_min": t["uL_min"], "N_min": t["N"], "S_min": t["S"]}
        except NoSolution:
            pass
    return {"u_L": u, "N": N, "S": S, **term}
