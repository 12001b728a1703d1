"""Complete shearing: the whole sample between the two plates as one py-pde PDE."""

from __future__ import annotations

import numba as nb
import numpy as np
from pde import CartesianGrid

from ..discrete import operator as op
from ..discrete.jacobian import block_jacobian, block_to_sparse, dense_jacobian
from ..discrete.layout import Diagnostics
from ..discrete.parameters import param_vector
from ..physics.history import History
from ..physics.history_jit import slope_at, value_at
from ..physics.params import Material
from ..physics.switches import Physics
from .base import Evaluation, ShearModel, fixed_mass_budgets, layer_record, stack


class GranularShearPDE(ShearModel):
    r"""Unsteady plane shear of a granular layer between a driven and a loaded plate
    (Johnson & Jackson 1987, made unsteady; docs/model.md §2 and §5).

    In the mass coordinate :math:`m` (mass per unit area above a point; :math:`m = 0` at
    the upper plate, :math:`m = M` at the lower plate, :math:`\partial_y = -\rho_p \nu
    \partial_m`):

    .. math::
        \partial_t u = -\partial_m \tau , \qquad
        \tfrac32 \partial_t T = \partial_m q + \frac{\mu_c (\partial_y u)^2 - I
            + (p_c/\nu)\, \partial_t \nu}{\rho_p \nu} ,

        p_c(\nu, T) + N_f(\nu) = N(t) + g m , \qquad H(t) = \int_0^M \frac{dm}{\rho_p \nu}

    where :math:`\tau = \mu_c \partial_y u + N_f \sin\phi\, \mathrm{sgn}(\partial_y u)` is
    the shear stress, :math:`q = -\kappa \partial_y T - \rho_p d T^{3/2} f_4 \partial_y \nu`
    the upward pseudo-thermal flux, :math:`\mu_c = \rho_p d \sqrt{T} f_2`, :math:`\kappa =
    \rho_p d \sqrt{T} f_3`, :math:`p_c = \rho_p f_1 T`, :math:`I = \rho_p f_5 T^{3/2}/d`,
    :math:`N_f = Fr/(\nu_0 - \nu)^n`, with the Johnson–Jackson wall conditions at
    :math:`m = 0` (upper plate, at rest) and :math:`m = M` (lower plate, at
    :math:`u_L(t)`). Mass is conserved exactly: every cell keeps its mass.

    The normal-stress balance is the quasi-static vertical momentum: the acoustic time
    :math:`\int dy/c`, :math:`c = \sqrt{(\partial\sigma/\partial\nu)/\rho_p}`, ≈ 1.5e-3 s (glass at
    1000 Pa, ∂σ/∂ν ≈ 2e5 Pa) is below the shear-diffusion time of the layer (≈ 0.1 s), so the
    model describes processes slower than about 10 ms (docs/model.md §5.2); the bulk-viscous
    normal stress is dropped with it, consistently in σ_yy and in the energy balance (it
    vanishes in every steady state). With vertical inertia:
    :class:`~transient.models.inertial.InertialShearPDE`.

    Load mode: N(t) is prescribed, H(t) follows. Volume mode: H = H_target is held and
    N(t) is what makes the cells fill it. Fields ``u`` (m/s) and ``lnT`` (ln of T in
    m²/s²) on a py-pde CartesianGrid over [0, M] in kg/m².
    """

    def __init__(self, mat: Material, physics: Physics, *, M: float, u_L: History, N: History,
                 mode: str = "load", H_target: float | None = None, bottom: str = "plate",
                 lock_rate: float | None = None):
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
            lock_rate: shear rate (1/s) below which a cell counts as not shearing in the
                output (``state_locked``, M_s, Δ); default 10 ε_shear (at least 0.01 1/s)
        """
        super().__init__(mat, physics, u_L, N, mode)
        self.M = float(M)
        self.H_target = H_target
        self.P = param_vector(mat, physics, bottom=bottom, volume=(mode == "volume"), H_target=H_target or 0.0)
        if mode == "volume":
            self.P[op.N_LAST] = N(0.0)
        self.lock_rate = 10.0 * max(physics.eps_shear, 1e-3) if lock_rate is None else float(lock_rate)

    def grid(self, points: int) -> CartesianGrid:
        """Uniform grid of ``points`` cells over the mass coordinate [0, M] (kg/m²)."""
        return CartesianGrid([[0.0, self.M]], [points], periodic=False)

    def evaluate(self, data: np.ndarray, t: float, extra=None, context=None) -> Evaluation:
        K = data.shape[1]
        out = np.empty((2, K))
        D = op.new_diag(K)
        ok = op.evaluate(np.ascontiguousarray(data[0]), np.ascontiguousarray(data[1]), self.M / K, self.N(t),
                         self.N.slope(t), self.u_L(t), 0.0, self.P, out[0], out[1], D)
        return Evaluation(out, Diagnostics(D, K), bool(ok))

    def ode_functions(self, K: int):
        """(fun, jac) of y = [u, ln T]: block-tridiagonal sparse Jacobian in load mode, dense
        in volume mode (N couples all cells); fun returns NaN where a wall or the volume
        constraint could not be solved."""
        dm = self.M / K
        D = op.new_diag(K)
        P = self.P.copy()
        uscale = max(float(np.max(np.abs(self.u_L.v))), 1e-3)
        volume = self.mode == "volume"
        N, uL = self.N, self.u_L

        drive = [None, 0.0, 0.0, 0.0]  # t, N, dN/dt, u_L: a step's Newton iterations share t

        def fun(t, y):
            out = np.empty(2 * K)
            if drive[0] != t:
                drive[:] = t, N(t), N.slope(t), uL(t)
            ok = op.evaluate(y[:K], y[K:], dm, drive[1], drive[2], drive[3], 0.0, P, out[:K], out[K:], D)
            if not ok:
                out[:] = np.nan
            return out

        def jac(t, y):
            args = (np.ascontiguousarray(y[:K]), np.ascontiguousarray(y[K:]), dm, N(t), N.slope(t), uL(t), 0.0,
                    P, D, uscale)
            if volume:
                return dense_jacobian(*args)[0]
            return block_to_sparse(block_jacobian(*args)[0])

        return fun, jac

    def make_evolution_rate(self, state, backend):
        """Compiled right-hand side f(data (2, K), t) for py-pde's numba backend."""
        return self.rhs_function()

    def rhs_function(self):
        """numba-compiled f(data, t) → rates; NaN where a wall or the volume solve failed."""
        return _make_rhs(self.P, self.M, self.N.t, self.N.v, self.u_L.t, self.u_L.v)

    # output -----------------------------------------------------------------------
    def output_variables(self) -> list[str]:
        return (["gap"] if self.mode == "volume" else []) + ["S", "N", "H", "u_L", "M_s", "Delta", "slip_upper", "slip_lower", "P_x", "dPdt", "F_lower",
                "F_upper", "E_PT", "dEdt", "Q_heat", "Q_diss", "Q_comp", "q_lower", "q_upper", "u", "lnT", "T",
                "nu", "p_c", "N_f", "sigma_yy", "tau", "tau_c", "tau_f", "q", "dudy", "state_locked", "y",
                "y_face"]

    def coordinates(self, K: int) -> dict:
        m = (np.arange(K) + 0.5) * self.M / K
        return {"m": (("cell",), m, {"units": "kg m-2", "long_name": "mass coordinate (mass per area above the "
                                                                   "cell centre)"})}

    def records(self, times, states, extras, snapshots):
        rows = []
        for t, s in zip(times, states):
            ev = self.evaluate(s, t)
            rows.append(self.layer_row(ev, s, t))
        return stack(rows, self.output_variables())

    def layer_row(self, ev: Evaluation, s: np.ndarray, t: float) -> dict:
        """The output variables of one record of the layer (state s (2, K) at t in s, its
        evaluation ev): profiles, series, the x-momentum and PT-energy budgets, the locked cells."""
        K = s.shape[1]
        dm = self.M / K
        r = layer_record(self, ev, s, t, dm)
        r.update(fixed_mass_budgets(ev, s, dm))
        gam = np.abs(ev.diag.dudy)
        locked = (gam[:-1] < self.lock_rate) & (gam[1:] < self.lock_rate)
        r["state_locked"] = locked.astype(float)
        r["M_s"] = dm * np.count_nonzero(~locked)
        r["Delta"] = float(np.sum(dm / (self.mat.rho_p * ev.diag.nu[~locked])))
        if self.mode == "volume":
            r["gap"] = self.H_target - r["H"]
        return r

    def stuck_walls(self, rec: dict) -> list[str]:
        """Walls that do not slide in a record: slip below 100 ε_slip, where the smoothed
        Coulomb wall law creeps and its width, not the physics, sets the slip (with the exact
        law such a wall is stuck). Empty without wall slip or with the plate at rest."""
        if not self.physics.wall_slip or self.physics.eps_slip <= 0 or not float(rec["u_L"]) > 0:
            return []
        lim = 100.0 * self.physics.eps_slip
        return [w for w in ("upper", "lower") if abs(float(rec[f"slip_{w}"])) < lim]

    def final_attrs(self, rec: dict) -> dict:
        return {"locked_fraction_final": 1.0 - float(rec["M_s"]) / self.M,
                "stuck_walls": ",".join(self.stuck_walls(rec)) or "none"}

    def final_warnings(self, rec: dict, settled: bool) -> list[str]:
        out = []
        locked = 1.0 - float(rec["M_s"]) / self.M  # the series is kept whatever the output switches
        if settled and locked > 0:
            out.append(f"{100 * locked:.0f} % of the cells are locked in the settled state (shear rate below "
                       f"{self.lock_rate:g} 1/s): complete shearing has no steady solution here (below the "
                       f"terminus); a preparation with a locked layer models partial shearing")
        for w in self.stuck_walls(rec) if settled else []:
            out.append(f"the {w} plate does not slide in the settled state (slip {float(rec[f'slip_{w}']):.2g} m/s, "
                       f"below 100 eps_slip, where the smoothed wall law creeps): with the exact law this is a "
                       f"stuck wall, not a complete-shearing steady state")
        if self.mode == "volume":
            gap = self.H_target - float(rec["H"])
            if gap > 1e-6 * self.H_target:
                out.append(f"the sample does not fill the cell at the end: N = 0 and H is {gap:.3g} m below "
                           f"H_target (the upper plate has lost contact; a cold sample at this nu_mean settles "
                           f"under its own weight)")
        return out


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
