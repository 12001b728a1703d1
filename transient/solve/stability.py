r"""Linear stability of a steady state under the *transient* equations.

The transient integrates the same finite-volume operator as the steady solver, but with the
smoothed Coulomb signs of :class:`~transient.physics.switches.Physics` (eps_shear = 0.05 1/s,
eps_slip = 5e-6 m/s by default) and, at constant volume, with the load N following from the
held height at every instant (the operator's own volume mode, which also carries the
compression term of dN/dt). A steady state is stable when every eigenvalue of that ODE's
Jacobian ∂(du/dt, d ln T/dt)/∂(u, ln T) has a negative real part; its *growth rate* is the
largest real part (1/s) of the eigenvalues found.

The Jacobian is taken at the steady state itself, which is an equilibrium of the smoothed
equations up to the smoothing's effect (tanh(γ/ε) − 1 ~ e^(−2|γ|/ε) in the bulk, ε²/(2 u_slip²)
at the walls: 1e-7 relative where measured); ``refine_state=True`` first moves it to the
exact zero of the smoothed operator (tests compare the two).

Eigenvalues: :func:`scipy.sparse.linalg.eigs` in shift-invert mode. The spectrum is that of
a diffusion problem: real or nearly real, from about −1e5 1/s (momentum diffusion across a
cell) up to the slow modes of a few to a few hundred 1/s that decide stability; a state
loses stability at a fold through a real eigenvalue crossing 0. The solver asks for the
``k`` = 6 eigenvalues nearest each shift of ``shifts`` (default only 0) and reports the
largest real part among them. The slow modes are well separated (e.g. −33, −180, −505 1/s
for glass at 1000 Pa, 1.2 m/s), so the six nearest 0 include the rightmost one; a distant
eigenvalue with a larger real part would need a complex pair of large imaginary part,
which the dense checks (tests, 30 random cases) have not shown. The dense check (every eigenvalue, numpy) is
:func:`dense_growth_rate`; tests compare the two.

Load mode: the Jacobian is block-tridiagonal (6 operator evaluations, sparse LU in the
shift-invert). Volume mode: N couples all cells; the Jacobian is the load-mode one with a
rank-2 border (:class:`VolumeJacobian`), shift-inverted by a sparse LU and the Woodbury
formula; the dense finite-difference Jacobian of the operator's volume mode (what the
transient's BDF uses) is the tested reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

from ..discrete import operator as op
from ..discrete.layout import Diagnostics
from ..discrete.jacobian import block_to_sparse, dense_jacobian
from ..discrete.normal_stress import dsigma_dnu
from ..discrete.parameters import param_vector
from ..physics.closures import f1_s
from ..physics.switches import Physics
from .steady import _height_row, block_jacobian_central

#: default shifts of the shift-invert eigen-solve (1/s), see the module docstring
SHIFTS = (0.0,)


def transient_physics(physics: Physics) -> Physics:
    """The transient's physics for steady physics ``physics``: the same switches with the
    default smoothing widths of :class:`Physics` where ``physics`` has none."""
    ref = Physics()
    return physics.replace(eps_shear=physics.eps_shear or ref.eps_shear, eps_slip=physics.eps_slip or ref.eps_slip)


@dataclass
class Stability:
    """Stability of one steady state under the transient equations (rates in 1/s)."""

    growth_rate: float  # largest real part of the eigenvalues found, 1/s
    eigenvalues: np.ndarray  # eigenvalues found (1/s), largest real part first
    refined: bool  # the state was refined to a zero of the smoothed operator

    @property
    def stable(self) -> bool:
        """Every eigenvalue found has a negative real part."""
        return bool(self.growth_rate < 0.0)


class VolumeJacobian:
    r"""The volume-mode transient Jacobian at a steady state as a banded matrix and a rank-2
    border, in block order [u, ln T] (1/s):

        J_vol = (I + g pᵀ)(J_L + f s_xᵀ)

    J_L: the load-mode Jacobian at the state's N (sparse, block-tridiagonal); f = ∂R/∂ln N
    (one more evaluation); s_x = −(∂H/∂x)/(∂H/∂ln N), the change of ln N that keeps the
    height; g = ∂(d ln T/dt)/∂Ṅ = b_j/T_j (the compression coupling) and p = ∂Ṅ/∂(T·d ln T/dt)
    = ω_j ρ_p f1_j T_j / Σ ω_i (1 − ρ_p f1_i b_i), ω_j = 1/(ν_j² ∂σ/∂ν): the operator's
    volume mode (:func:`transient.discrete.operator.evaluate`) linearised where its load-mode
    rates vanish (there Ṅ = 0, so only its derivative enters). ``solve_shifted`` applies
    (J_vol − σI)⁻¹ by one sparse LU and the Woodbury formula: O(K) per shift instead of
    the 2K evaluations of the dense Jacobian (88 ms at 41 cells) and its O(K³) LU."""

    def __init__(self, JL, f, sx, g, p):
        self.JL = JL.tocsc()
        self.f, self.sx, self.g, self.p = f, sx, g, p
        self.n = JL.shape[0]
        self.shape = (self.n, self.n)
        self.dtype = np.dtype(float)
        # J_vol = J_L + U Vᵀ with U = [f, g], V = [s_x, J_Lᵀp + (p·f) s_x]
        self.U = np.column_stack([f, g])
        self.V = np.column_stack([sx, self.JL.T @ p + float(p @ f) * sx])

    def matvec(self, x):
        """J_vol x (1/s times the units of x)."""
        return self.JL @ x + self.U @ (self.V.T @ x)

    def dense(self) -> np.ndarray:
        """J_vol as a dense array (for checks)."""
        return self.JL.toarray() + self.U @ self.V.T

    def shifted_inverse(self, sigma: float):
        """A LinearOperator applying (J_vol − σI)⁻¹ (Woodbury with a sparse LU of J_L − σI)."""
        from scipy.sparse import identity
        from scipy.sparse.linalg import LinearOperator, splu

        lu = splu((self.JL - sigma * identity(self.n, format="csc")).tocsc())
        AiU = lu.solve(self.U)
        cap = np.eye(2) + self.V.T @ AiU

        def mv(x):
            y = lu.solve(np.asarray(x, float).ravel())
            return y - AiU @ np.linalg.solve(cap, self.V.T @ y)

        return LinearOperator(self.shape, matvec=mv, dtype=float)


def _volume_jacobian(pr, u, w, s, physics_t: Physics) -> VolumeJacobian:
    """:class:`VolumeJacobian` of the steady state (u, w, s = ln N) of the problem ``pr``."""
    K = u.size
    N = math.exp(s)
    P = param_vector(pr.mat, physics_t, bottom=pr_bottom(pr))
    D = op.new_diag(K)
    J, F = block_jacobian_central(u, w, pr.dm, N, 0.0, pr.u_L, 0.0, P, D, pr.uscale)
    JL = block_to_sparse(J)
    c = np.empty(2 * K)
    _, dHs = _height_row(D, pr.dm, N, P, c)
    d = Diagnostics(D, K)
    nu = d.nu.copy()
    T = d.T.copy()
    h = 1e-6
    dup, dwp, dum, dwm = (np.empty(K) for _ in range(4))
    op.evaluate(u, w, pr.dm, math.exp(s + h), 0.0, pr.u_L, 0.0, P, dup, dwp, D)
    op.evaluate(u, w, pr.dm, math.exp(s - h), 0.0, pr.u_L, 0.0, P, dum, dwm, D)
    f = np.concatenate([(dup - dum) / (2 * h), (dwp - dwm) / (2 * h)])
    sx = np.concatenate([np.zeros(K), -c[1::2] / dHs])
    rho = P[op.RHO]
    fr1 = np.array([rho * f1_s(nu[j], P[op.ETA], P[op.NU0]) for j in range(K)])
    sig_nu = np.array([dsigma_dnu(nu[j], T[j], P) for j in range(K)])
    omega = 1.0 / (nu * nu * sig_nu)
    if P[op.SW_COMPRESSION] > 0.5:
        cc = fr1 * T / (rho * nu * nu * sig_nu)  # p_c/(ρ_p ν² ∂σ/∂ν), p_c = ρ_p f1 T
        b = cc / (1.5 + cc * fr1)
    else:
        b = np.zeros(K)
    wsum = float(np.sum(omega * (1.0 - fr1 * b)))
    g = np.concatenate([np.zeros(K), b / T])
    p = np.concatenate([np.zeros(K), omega * fr1 * T / wsum])
    return VolumeJacobian(JL, f, sx, g, p)


def pr_bottom(pr) -> str:
    """"plate" or "interface": the lower wall of the steady solver's problem ``pr``."""
    return "interface" if pr.P[op.EW_B] != pr.mat.e_w or pr.P[op.PHIP_B] != pr.mat.phi_prime else "plate"


def transient_jacobian(family, z, lam, physics_t: Physics, *, dense_volume: bool = False):
    """The transient ODE's Jacobian (block order [u, ln T], SI rates) at the state z of
    ``family`` at λ: scipy sparse (load mode), a :class:`VolumeJacobian` (volume mode) or,
    with ``dense_volume``, the dense finite-difference Jacobian of the operator's own volume
    mode (2K evaluations: the reference the bordered form is tested against)."""
    pr = family.with_physics(physics_t).problem(lam) if family.physics != physics_t else family.problem(lam)
    u, w, s = family.split(z)
    u = np.ascontiguousarray(u)
    w = np.ascontiguousarray(w)
    D = op.new_diag(family.K)
    if family.volume and not dense_volume:
        return _volume_jacobian(pr, u, w, s, physics_t)
    if family.volume:
        P = param_vector(pr.mat, physics_t, bottom=family.bottom, volume=True, H_target=pr.H_target)
        P[op.N_LAST] = math.exp(s)
        J, _ = dense_jacobian(u, w, pr.dm, math.exp(s), 0.0, pr.u_L, 0.0, P, D, pr.uscale)
        return J
    J, _ = block_jacobian_central(u, w, pr.dm, pr.N, 0.0, pr.u_L, 0.0, pr.P, D, pr.uscale)
    return block_to_sparse(J)


def refine(family, z, lam, physics_t: Physics):
    """(z_t, refined): the zero of the smoothed (transient) equations next to z, by at most 8
    Newton steps; z itself if they do not converge."""
    ft = family.with_physics(physics_t)
    zt, ok, _ = ft.newton(z, lam, maxit=8)
    return (zt, True) if ok else (z, False)


def stability(family, z, lam, *, physics_t: Physics | None = None, k: int = 6, shifts=SHIFTS,
              refine_state: bool = False) -> Stability:
    """Stability (:class:`Stability`) of the steady state z of ``family`` at λ under the
    transient equations with physics ``physics_t`` (default :func:`transient_physics` of
    the family's physics). ``k`` eigenvalues nearest each of ``shifts`` (1/s).
    ``refine_state``: first move z to the smoothed operator's zero next to it (module
    docstring; off by default: it costs three more Jacobians of the smoothed operator, 2 ms
    each at 41 cells, and changes the growth rate by < 1e-4 relative where tested)."""
    ph = physics_t or transient_physics(family.physics)
    zt, refined = refine(family, z, lam, ph) if refine_state else (z, False)
    A = transient_jacobian(family, zt, lam, ph)
    n = A.shape[0]
    kk = max(1, min(k, n - 2))
    vals = []
    for sig in shifts:
        try:
            if isinstance(A, VolumeJacobian):
                op_ = LinearOperator(A.shape, matvec=A.matvec, dtype=float)
                vals.append(eigs(op_, k=kk, sigma=sig, which="LM", OPinv=A.shifted_inverse(sig),
                                 return_eigenvectors=False, tol=1e-10))
            else:
                vals.append(eigs(A, k=kk, sigma=sig, which="LM", return_eigenvectors=False, tol=1e-10))
        except ArpackNoConvergence as e:  # keep what did converge
            vals.append(e.eigenvalues)
    ev = np.concatenate(vals)
    ev = ev[np.argsort(-ev.real)]
    return Stability(growth_rate=float(ev.real[0]), eigenvalues=ev, refined=refined)


def dense_growth_rate(family, z, lam, *, physics_t: Physics | None = None, h: float = 1e-5) -> float:
    """The reference for :func:`stability`: the largest real part (1/s) of every eigenvalue
    (numpy) of the dense Jacobian of the transient's own right-hand side
    (:meth:`GranularShearPDE.ode_functions`, load or volume mode) by central differences of
    relative step ``h`` (1e-5: the result changes by < 1e-6 relative between 1e-4 and 1e-6)."""
    from ..models.shear import GranularShearPDE
    from ..physics.history import History

    ph = physics_t or transient_physics(family.physics)
    pr = family.problem(lam)
    K = family.K
    u, w, s = family.split(z)
    N = math.exp(s) if family.volume else pr.N
    eq = GranularShearPDE(pr.mat, ph, M=pr.M, u_L=History.from_table(pr.u_L, "u_L", "m/s"),
                          N=History.from_table(N, "N", "Pa"), mode="volume" if family.volume else "load",
                          H_target=pr.H_target if family.volume else None, bottom=family.bottom)
    fun, _ = eq.ode_functions(K)
    x = np.concatenate([u, w])
    J = np.empty((2 * K, 2 * K))
    for j in range(2 * K):
        d = h * (max(abs(x[j]), pr.uscale) if j < K else max(abs(x[j]), 1.0))
        xp = x.copy()
        xm = x.copy()
        xp[j] += d
        xm[j] -= d
        J[:, j] = (fun(0.0, xp) - fun(0.0, xm)) / (2 * d)
    return float(np.max(np.linalg.eigvals(J).real))
