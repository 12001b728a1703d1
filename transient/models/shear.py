r"""The unsteady frictional–collisional layer as a py-pde PDE class.

The mathematical definition (docs/model.md §5), in the mass coordinate m (mass per unit area
above a point; m = 0 at the upper plate, m = M at the lower plate, ∂/∂y = −ρ_p ν ∂/∂m)::

    ∂u/∂t        = −∂τ/∂m,                     τ = μ_c ∂u/∂y + N_f(ν) sin φ sgn(∂u/∂y)
    (3/2) ∂T/∂t  = ∂q/∂m + [μ_c (∂u/∂y)² − I + (p_c/ν) ∂ν/∂t] / (ρ_p ν),
                                               q = −κ ∂T/∂y − ρ_p d T^{3/2} f4 ∂ν/∂y
    p_c(ν, T) + N_f(ν) = σ_yy = N(t) + g m     (quasi-static vertical momentum)
    H(t) = ∫_0^M dm / (ρ_p ν)

with the Johnson–Jackson wall conditions at m = 0 (upper plate, at rest) and m = M
(lower plate, driven at u_L(t)). Mass conservation ∂ν/∂t + ∂(νv)/∂y = 0 holds exactly
because every cell keeps its mass; v follows from the motion of the cell faces.

Load mode: N(t) is prescribed and H(t) follows. Volume mode: H is held at H_target and
N(t) is whatever keeps Σ Δm/(ρ_p ν) = H_target.

Quasi-static vertical momentum: the vertical acceleration of the sample relaxes on the
acoustic time √(ρ_p ν H²/(∂σ/∂ν)) ≈ 1e-5 s (glass, ∂σ/∂ν ≈ n N/(ν0−ν) ≈ 1e5–1e6 Pa), far
below the shear and thermal times (0.01–1 s) that the solver resolves, so σ_yy = N + g m
is taken to hold at every instant. The bulk-viscous normal stress (η μ_b + 4/3 μ_c) ∂v/∂y
is neglected alongside, consistently in σ_yy and in the PT energy; it vanishes in every
steady state. Vertical inertia would enter as a further unknown per face and is left to a
later scene option.

Fields: ``u`` (m/s) and ``lnT`` (ln of T in m²/s²) on a py-pde CartesianGrid over
[0, M] in kg/m².
"""

from __future__ import annotations

import numba as nb
import numpy as np
from pde import CartesianGrid, FieldCollection, ScalarField
from pde.pdes.base import PDEBase

from ..discrete import operator as op
from ..physics.history import History, slope_at, value_at
from ..discrete.jacobian import block_jacobian, block_to_sparse, dense_jacobian
from ..discrete.parameters import param_vector
from ..physics.switches import Physics
from ..physics.params import Material


class GranularShearPDE(PDEBase):
    """Unsteady plane shear of a granular layer (Johnson & Jackson 1987), see module docstring."""

    explicit_time_dependence = True
    check_implementation = False

    def __init__(self, mat: Material, physics: Physics, *, M: float, u_L: History, N: History,
                 mode: str = "load", H_target: float | None = None, bottom: str = "plate"):
        """
        Args:
            mat: material parameters (SI)
            physics: switches and regularisations
            M: mass of the simulated layer per unit area, kg/m²
            u_L: lower-plate speed history, m/s
            N: load history, Pa (in volume mode only the first guess of N)
            mode: "load" or "volume"
            H_target: height held in volume mode, m
            bottom: "plate" or "interface" (the lower wall is a locked layer's surface)
        """
        super().__init__()
        if mode not in ("load", "volume"):
            raise ValueError(f"mode must be 'load' or 'volume', not {mode!r}")
        self.mat = mat
        self.physics = physics
        self.M = float(M)
        self.u_L = u_L
        self.N = N
        self.mode = mode
        self.H_target = H_target
        self.P = param_vector(mat, physics, bottom=bottom, volume=(mode == "volume"),
                              H_target=H_target or 0.0)
        if mode == "volume":
            self.P[op.N_LAST] = N(0.0)

    # ------------------------------------------------------------------------------
    def grid(self, points: int) -> CartesianGrid:
        """Uniform grid of ``points`` cells over the mass coordinate [0, M] (kg/m²)."""
        return CartesianGrid([[0.0, self.M]], [points], periodic=False)

    def state(self, grid: CartesianGrid, u: np.ndarray, T: np.ndarray) -> FieldCollection:
        """State from velocity (m/s) and granular temperature (m²/s²) per cell."""
        return FieldCollection(
            [ScalarField(grid, np.asarray(u, float), label="u"),
             ScalarField(grid, np.log(np.asarray(T, float)), label="lnT")]
        )

    def breakpoints(self) -> np.ndarray:
        """Kinks of the driving histories (s); the implicit solver restarts there."""
        return np.unique(np.concatenate([self.u_L.kinks(), self.N.kinks()]))

    def _args(self, grid):
        K = grid.shape[0]
        return K, self.M / K

    def evaluate(self, data: np.ndarray, t: float):
        """Rates (2, K), diagnostics D (see operator) and success flag at time t (s)."""
        K = data.shape[1]
        out = np.empty_like(data)
        D = op.new_diag(K)
        ok = op.evaluate(data[0], data[1], self.M / K, self.N(t), self.N.slope(t), self.u_L(t), 0.0,
                         self.P, out[0], out[1], D)
        return out, D, ok

    n_extra = 0  # no unknowns besides the fields

    def ode_functions(self, K: int):
        """(fun, jac) of the flattened ODE y = [u, ln T] for scipy's implicit steppers; fun
        returns NaN where a wall or the volume constraint could not be solved, so the stepper
        shortens its step instead of accepting garbage (the solver counts such evaluations)."""
        dm = self.M / K
        D = op.new_diag(K)
        P = self.P.copy()
        uscale = max(float(np.max(np.abs(self.u_L.v))), 1e-3)
        volume = self.mode == "volume"
        N, uL = self.N, self.u_L

        def fun(t, y):
            out = np.empty(2 * K)
            ok = op.evaluate(y[:K], y[K:], dm, N(t), N.slope(t), uL(t), 0.0, P, out[:K], out[K:], D)
            if not ok:
                out[:] = np.nan
            return out

        def jac(t, y):
            u = np.ascontiguousarray(y[:K])
            w = np.ascontiguousarray(y[K:])
            args = (u, w, dm, N(t), N.slope(t), uL(t), 0.0, P, D, uscale)
            if volume:
                return dense_jacobian(*args)[0]
            return block_to_sparse(block_jacobian(*args)[0])

        return fun, jac

    def evolution_rate(self, state: FieldCollection, t: float = 0) -> FieldCollection:  # type: ignore
        out, _, ok = self.evaluate(state.data, t)
        if not ok:
            out[:] = np.nan
        res = state.copy()
        res.data[:] = out
        return res

    def make_evolution_rate(self, state, backend):
        """Compiled right-hand side f(data (2, K), t) for py-pde's numba backend."""
        return self.rhs_function()

    def rhs_function(self):
        """numba-compiled f(data, t) -> rates; NaN where a wall or volume solve failed."""
        P = self.P
        M = self.M
        tN, vN, tU, vU = self.N.t, self.N.v, self.u_L.t, self.u_L.v
        return _make_rhs(P, M, tN, vN, tU, vU)


def _make_rhs(P, M, tN, vN, tU, vU):
    evaluate = op.evaluate
    new = op.NDIAG
    nscal = op.NSCAL

    @nb.njit
    def rhs(data, t):
        K = data.shape[1]
        out = np.empty_like(data)
        D = np.zeros((new, max(K + 1, nscal)))
        Pw = P.copy()  # closure arrays are read-only constants in numba; volume mode writes N_LAST
        ok = evaluate(data[0], data[1], M / K, value_at(t, tN, vN), slope_at(t, tN, vN),
                      value_at(t, tU, vU), 0.0, Pw, out[0], out[1], D)
        if not ok:
            out[:] = np.nan
        return out

    return rhs
